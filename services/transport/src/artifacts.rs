//! Run artifacts: files a learner serves to its actors (a selector's skill checkpoints), named
//! and checked by size and SHA-256, their chunked `ArtifactChunk` codec, and the actor's
//! content-addressed cache that writes them atomically and reuses what it already holds.

use std::io::Write;
use std::path::{Path, PathBuf};

use devvfs_proto::v1::ArtifactChunk;
use prost::bytes::Bytes;
use sha2::{Digest, Sha256};

use crate::error::TransportError;

/// One file of a run's manifest (the assignment's `artifacts`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArtifactInfo {
    /// e.g. `skills/left/model.safetensors`.
    pub name: String,
    /// SHA-256 of the whole file, lowercase hex.
    pub sha256: String,
    pub size: u64,
}

/// An artifact as the learner holds it: its manifest entry and its bytes (shared by every
/// stream that sends it).
#[derive(Clone, Debug)]
pub struct Artifact {
    pub info: ArtifactInfo,
    pub data: Bytes,
}

impl Artifact {
    /// Names `data` and computes its size and SHA-256.
    pub fn new(name: &str, data: Bytes) -> Result<Self, TransportError> {
        if name.is_empty() || name.len() > 1024 {
            return Err(artifact_error(name, format!("a name of {} bytes (1 to 1024)", name.len())));
        }
        let info = ArtifactInfo { name: name.to_string(), sha256: sha256_hex(&data), size: data.len() as u64 };
        Ok(Artifact { info, data })
    }

    /// The artifact as `GetArtifact` sends it: consecutive pieces of at most `max_chunk_bytes`
    /// (none for an empty file); each piece shares the artifact's buffer.
    pub fn chunks(&self, max_chunk_bytes: usize) -> Vec<ArtifactChunk> {
        let step = max_chunk_bytes.max(1);
        (0..self.data.len()).step_by(step).map(|at| ArtifactChunk { offset: at as u64, data: self.data.slice(at..(at + step).min(self.data.len())) }).collect()
    }
}

fn artifact_error(name: &str, detail: impl Into<String>) -> TransportError {
    TransportError::Artifact { name: name.to_string(), detail: detail.into() }
}

/// SHA-256 of `data`, lowercase hex (64 characters).
pub fn sha256_hex(data: &[u8]) -> String {
    hex(&Sha256::digest(data))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 (hex) and size of the file at `path`, read in pieces.
pub fn file_sha256(path: &Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let n = std::io::copy(&mut f, &mut h)?;
    Ok((hex(&h.finalize()), n))
}

/// Checks that `data` is the artifact `info` describes: its size, then its SHA-256.
pub fn verify(info: &ArtifactInfo, data: &[u8]) -> Result<(), TransportError> {
    if data.len() as u64 != info.size {
        return Err(artifact_error(&info.name, format!("{} bytes received, the manifest says {}", data.len(), info.size)));
    }
    let got = sha256_hex(data);
    if got != info.sha256 {
        return Err(artifact_error(&info.name, format!("SHA-256 {got}, the manifest says {} (corrupted in transit or on the learner's disk)", info.sha256)));
    }
    Ok(())
}

/// Reassembles one artifact from its `ArtifactChunk`s: each must start where the last one
/// ended and none may run past the manifest's size; [`ArtifactAssembler::finish`] verifies it.
pub struct ArtifactAssembler {
    info: ArtifactInfo,
    data: Vec<u8>,
}

impl ArtifactAssembler {
    pub fn new(info: &ArtifactInfo) -> Self {
        // The size is the learner's word; reserve at most 64 MiB up front.
        let reserve = info.size.min(64 << 20) as usize;
        ArtifactAssembler { info: info.clone(), data: Vec::with_capacity(reserve) }
    }

    pub fn push(&mut self, c: &ArtifactChunk) -> Result<(), TransportError> {
        let at = self.data.len() as u64;
        if c.offset != at {
            return Err(artifact_error(&self.info.name, format!("a chunk at offset {}, expected {at}", c.offset)));
        }
        if at + c.data.len() as u64 > self.info.size {
            return Err(artifact_error(&self.info.name, format!("chunks run to {} bytes, the manifest says {}", at + c.data.len() as u64, self.info.size)));
        }
        self.data.extend_from_slice(&c.data);
        Ok(())
    }

    /// The whole artifact, verified against its manifest entry ([`verify`]).
    pub fn finish(self) -> Result<Vec<u8>, TransportError> {
        verify(&self.info, &self.data)?;
        Ok(self.data)
    }
}

/// The actor's artifact cache: a group of files (one skill checkpoint) lives in
/// `DIR/<sha256>/<file name>`, where the digest is that of the group's manifest (the lines
/// `<file sha256>  <file name>`, sorted by name, as `sha256sum` prints them), so a directory
/// holds exactly one version of its files. Files are written to a temporary name and renamed,
/// so a crash never leaves a half-written one, and reused when their SHA-256 is right.
pub struct ArtifactCache {
    dir: PathBuf,
}

impl ArtifactCache {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        ArtifactCache { dir: dir.into() }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The directory holding `files` ((file name, manifest entry)), fetching with `fetch`
    /// (and verifying) every file not already there with the right SHA-256.
    pub fn materialise(
        &self,
        files: &[(&str, &ArtifactInfo)],
        mut fetch: impl FnMut(&ArtifactInfo) -> Result<Vec<u8>, TransportError>,
    ) -> Result<PathBuf, TransportError> {
        let mut lines: Vec<String> = Vec::with_capacity(files.len());
        for (file, info) in files {
            if file.is_empty() || *file == "." || *file == ".." || file.contains(['/', '\\', '\0']) {
                return Err(artifact_error(&info.name, format!("{file:?} is not a plain file name")));
            }
            if info.sha256.len() != 64 || !info.sha256.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()) {
                return Err(artifact_error(&info.name, format!("SHA-256 {:?} is not 64 lowercase hex digits", info.sha256)));
            }
            lines.push(format!("{}  {file}\n", info.sha256));
        }
        lines.sort_by(|a, b| a[66..].cmp(&b[66..]));
        let dir = self.dir.join(sha256_hex(lines.concat().as_bytes()));
        let io = |name: &str, what: &str, path: &Path, e: std::io::Error| artifact_error(name, format!("{what} {}: {e}", path.display()));
        std::fs::create_dir_all(&dir).map_err(|e| io(&files.first().map_or(String::new(), |f| f.1.name.clone()), "creating", &dir, e))?;
        for (file, info) in files {
            let path = dir.join(file);
            match file_sha256(&path) {
                Ok((sha, size)) if sha == info.sha256 && size == info.size => {
                    tracing::debug!(artifact = %info.name, path = %path.display(), "artifact already cached");
                    continue;
                }
                Ok((sha, _)) => tracing::warn!(artifact = %info.name, path = %path.display(), found = %sha, want = %info.sha256, "a cached artifact has the wrong SHA-256; fetching it again"),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&info.name, "reading", &path, e)),
            }
            let data = fetch(info)?;
            verify(info, &data)?;
            let tmp = dir.join(format!(".{file}.{}.tmp", std::process::id()));
            let write = || -> std::io::Result<()> {
                let mut f = std::fs::File::create(&tmp)?;
                f.write_all(&data)?;
                f.sync_all()
            };
            if let Err(e) = write() {
                let _ = std::fs::remove_file(&tmp);
                return Err(io(&info.name, "writing", &tmp, e));
            }
            std::fs::rename(&tmp, &path).map_err(|e| io(&info.name, "renaming into", &path, e))?;
            tracing::info!(artifact = %info.name, path = %path.display(), bytes = info.size, "artifact fetched into the cache");
        }
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Artifact {
        let data: Vec<u8> = (0..10_000u32).map(|i| (i * 7 % 251) as u8).collect();
        Artifact::new("skills/left/model.safetensors", Bytes::from(data)).unwrap()
    }

    fn assemble(info: &ArtifactInfo, chunks: &[ArtifactChunk]) -> Result<Vec<u8>, TransportError> {
        let mut asm = ArtifactAssembler::new(info);
        for c in chunks {
            asm.push(c)?;
        }
        asm.finish()
    }

    fn message(e: TransportError) -> String {
        match e {
            TransportError::Artifact { name, detail } => format!("{name}: {detail}"),
            other => panic!("not an artifact error: {other}"),
        }
    }

    #[test]
    fn sha256_is_the_standard_digest() {
        assert_eq!(sha256_hex(b""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }

    #[test]
    fn chunks_reassemble_and_verify() {
        let a = sample();
        let chunks = a.chunks(4096);
        assert_eq!(chunks.len(), 3);
        assert!(chunks.iter().all(|c| c.data.len() <= 4096));
        assert_eq!(assemble(&a.info, &chunks).unwrap(), a.data.to_vec());
        assert!(Artifact::new("empty", Bytes::new()).unwrap().chunks(4096).is_empty());
        let e = Artifact::new("empty", Bytes::new()).unwrap();
        assert_eq!(assemble(&e.info, &[]).unwrap(), Vec::<u8>::new());
    }

    #[test]
    fn a_corrupted_chunk_is_refused() {
        let a = sample();
        let mut chunks = a.chunks(4096);
        let mut bad = chunks[1].data.to_vec();
        bad[17] ^= 0x40;
        chunks[1].data = Bytes::from(bad);
        let m = message(assemble(&a.info, &chunks).unwrap_err());
        assert!(m.contains("SHA-256") && m.contains(&a.info.sha256), "{m}");
    }

    #[test]
    fn missing_reordered_or_excess_chunks_are_refused() {
        let a = sample();
        let chunks = a.chunks(4096);
        let m = message(assemble(&a.info, &chunks[..2]).unwrap_err());
        assert!(m.contains("8192 bytes received, the manifest says 10000"), "{m}");
        let m = message(assemble(&a.info, &[chunks[0].clone(), chunks[2].clone()]).unwrap_err());
        assert!(m.contains("offset 8192, expected 4096"), "{m}");
        let mut more = chunks.clone();
        more.push(ArtifactChunk { offset: 10_000, data: Bytes::from_static(b"x") });
        let m = message(assemble(&a.info, &more).unwrap_err());
        assert!(m.contains("run to 10001 bytes"), "{m}");
    }

    #[test]
    fn a_wrong_hash_in_the_manifest_is_refused() {
        let a = sample();
        let mut info = a.info.clone();
        info.sha256 = sha256_hex(b"something else");
        let m = message(assemble(&info, &a.chunks(4096)).unwrap_err());
        assert!(m.contains("corrupted"), "{m}");
    }

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("devvfs-artifacts-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn cache_writes_verifies_and_reuses() {
        let root = temp_dir("cache");
        let cache = ArtifactCache::new(&root);
        let (w, m) = (sample(), Artifact::new("skills/left/meta.json", Bytes::from_static(b"{\"a\": 1}")).unwrap());
        let files = [("model.safetensors", &w.info), ("meta.json", &m.info)];
        let by_name = |i: &ArtifactInfo| if i.name == w.info.name { w.data.to_vec() } else { m.data.to_vec() };
        let mut fetched = 0;
        let dir = cache.materialise(&files, |i| {
            fetched += 1;
            Ok(by_name(i))
        })
        .unwrap();
        assert_eq!(fetched, 2);
        assert_eq!(dir.parent(), Some(root.as_path()));
        assert_eq!(file_sha256(&dir.join("model.safetensors")).unwrap(), (w.info.sha256.clone(), w.info.size));
        assert_eq!(std::fs::read(dir.join("meta.json")).unwrap(), b"{\"a\": 1}");
        // No temporary files stay behind.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
        // Again: nothing fetched; the same directory whatever the order of the files.
        let again = cache.materialise(&[files[1], files[0]], |_| panic!("fetched a cached artifact")).unwrap();
        assert_eq!(again, dir);
        // A damaged cached file is fetched again.
        std::fs::write(dir.join("meta.json"), b"{\"a\": 2}").unwrap();
        let mut refetched = Vec::new();
        cache
            .materialise(&files, |i| {
                refetched.push(i.name.clone());
                Ok(by_name(i))
            })
            .unwrap();
        assert_eq!(refetched, vec![m.info.name.clone()]);
        assert_eq!(std::fs::read(dir.join("meta.json")).unwrap(), b"{\"a\": 1}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn cache_refuses_bytes_that_do_not_match_and_writes_nothing() {
        let root = temp_dir("cache-bad");
        let cache = ArtifactCache::new(&root);
        let w = sample();
        let e = cache.materialise(&[("model.safetensors", &w.info)], |_| Ok(b"not the weights".to_vec())).unwrap_err();
        assert!(message(e).contains("15 bytes received, the manifest says 10000"));
        let mut same_size = w.data.to_vec();
        same_size[0] ^= 1;
        let e = cache.materialise(&[("model.safetensors", &w.info)], |_| Ok(same_size.clone())).unwrap_err();
        assert!(message(e).contains("SHA-256"));
        let dirs: Vec<_> = std::fs::read_dir(&root).unwrap().map(|d| d.unwrap().path()).collect();
        assert_eq!(dirs.len(), 1);
        assert_eq!(std::fs::read_dir(&dirs[0]).unwrap().count(), 0, "nothing written for refused bytes");
        let e = cache.materialise(&[("../evil", &w.info)], |_| Ok(w.data.to_vec())).unwrap_err();
        assert!(message(e).contains("not a plain file name"));
        let mut upper = w.info.clone();
        upper.sha256 = upper.sha256.to_uppercase();
        assert!(message(cache.materialise(&[("x", &upper)], |_| Ok(w.data.to_vec())).unwrap_err()).contains("lowercase hex"));
        let _ = std::fs::remove_dir_all(&root);
    }
}

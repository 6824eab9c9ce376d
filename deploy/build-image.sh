#!/usr/bin/env bash
# Builds the devvfs image (deploy/Containerfile) from this checkout's release binaries:
#   1. stages target/image-root: the binaries (stripped), .deps/mujoco/lib's libmujoco, the
#      shared libraries they link (found with ldd, with the dynamic loader), /etc/passwd and
#      /etc/group for user 65532, empty /tmp and /data;
#   2. builds it with buildah (else podman, else docker) as devvfs:VERSION (first argument,
#      default the workspace version), unless --stage-only.
# Prerequisites: cargo build --release --workspace --bins; scripts/setup.sh (MuJoCo).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
stage_only=0
args=()
for a in "$@"; do
  case "$a" in
    --stage-only) stage_only=1 ;;
    *) args+=("$a") ;;
  esac
done
version="${args[0]:-$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)}"
tag="devvfs:$version"
bins=(orchestrator learner actor devvfs-train-ppo devvfs-train-selector devvfs-train-hiro devvfs-calibrate devvfs-replay)
stage="$root/target/image-root"
mj="$root/.deps/mujoco/lib"
[ -e "$mj/libmujoco.so.3.17.0" ] || { echo "build-image: $mj/libmujoco.so.3.17.0 is missing (run scripts/setup.sh)" >&2; exit 1; }
for b in "${bins[@]}"; do
  [ -x "target/release/$b" ] || { echo "build-image: target/release/$b is missing (cargo build --release --workspace --bins)" >&2; exit 1; }
done
rm -rf "$stage"
mkdir -p "$stage/usr/local/bin" "$stage/usr/local/lib/devvfs" "$stage/etc" "$stage/tmp" "$stage/data"
chmod 1777 "$stage/tmp" "$stage/data"   # COPY makes them root's; writable without a volume too
for b in "${bins[@]}"; do
  strip --strip-debug -o "$stage/usr/local/bin/$b" "target/release/$b"
done
cp "$mj/libmujoco.so.3.17.0" "$stage/usr/local/lib/devvfs/"
ln -sfn libmujoco.so.3.17.0 "$stage/usr/local/lib/devvfs/libmujoco.so"
# The libraries the binaries link (glibc, libstdc++, libgcc_s) and the dynamic loader, at the
# paths the binaries ask for.
libs="$(for b in "${bins[@]}"; do LD_LIBRARY_PATH="$mj" ldd "target/release/$b"; done | awk '$2 == "=>" && $3 ~ /^\// {print $3} $1 ~ /^\// {print $1}' | grep -v libmujoco | sort -u)"
for l in $libs; do
  mkdir -p "$stage$(dirname "$l")"
  cp -L "$l" "$stage$l"
done
printf 'root:x:0:0:root:/root:/sbin/nologin\ndevvfs:x:65532:65532:devvfs:/data:/sbin/nologin\n' > "$stage/etc/passwd"
printf 'root:x:0:\ndevvfs:x:65532:\n' > "$stage/etc/group"
echo "build-image: staged $stage ($(du -sh "$stage" | cut -f1))" >&2
[ "$stage_only" = 1 ] && exit 0
if command -v buildah >/dev/null; then
  buildah bud --layers=false -f deploy/Containerfile -t "$tag" "$stage"
elif command -v podman >/dev/null; then
  podman build -f deploy/Containerfile -t "$tag" "$stage"
elif command -v docker >/dev/null; then
  docker build -f deploy/Containerfile -t "$tag" "$stage"
else
  echo "build-image: no buildah, podman or docker; the staged root is in $stage" >&2; exit 1
fi
echo "build-image: built $tag (save it: buildah push $tag docker-archive:devvfs.tar:$tag)" >&2

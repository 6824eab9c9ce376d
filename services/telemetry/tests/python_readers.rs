//! Other people's readers open our files: Python's `mcap` package reads a recording (topics,
//! schemas, JSON messages), and tensorboardX's protobuf `Event` and its masked CRC-32C read an
//! event file. Both come from scripts/requirements-reference.txt, installed into .venv by
//! scripts/setup.sh.

use std::path::{Path, PathBuf};
use std::process::Command;

use devvfs_envs::registry;
use devvfs_algos::presets;
use devvfs_algos::Trainer;
use devvfs_telemetry::metrics::MetricsWriter;
use devvfs_telemetry::record::{record_episode, RecordEpisode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn python(script: &str, arg: &Path) -> String {
    let py = root().join(".venv/bin/python");
    assert!(py.exists(), "{} is missing: run scripts/setup.sh", py.display());
    let out = Command::new(&py).args(["-c", script]).arg(arg).output().unwrap();
    assert!(out.status.success(), "python failed (run scripts/setup.sh if a package is missing):\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

const READ_MCAP: &str = r#"
import sys, json
from mcap.reader import make_reader
topics, schemas, rewards, meta = {}, {}, [], None
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    md = [m.name for m in r.iter_metadata()]
    for schema, channel, message in r.iter_messages():
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
        schemas[channel.topic] = [schema.name, schema.encoding, channel.message_encoding]
        json.loads(schema.data)
        d = json.loads(message.data)
        if channel.topic == "/episode/step": rewards.append(d["reward"])
        if channel.topic == "/episode/meta": meta = d
    s = r.get_summary()
    comp = sorted({c.compression for c in s.chunk_indexes})
print(json.dumps({"topics": topics, "schemas": schemas, "return": sum(rewards), "env": meta["env_id"], "metadata": md, "compression": comp}))
"#;

#[test]
fn python_mcap_reads_a_recording() {
    let dir = std::env::temp_dir().join(format!("devvfs-py-mcap-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (ppo, run) = presets::cartpole(0);
    let t = Trainer::new(|| registry::make("CartPole-v1"), ppo, run).unwrap();
    let ck = dir.join("ck");
    t.checkpoint().unwrap().save(&ck).unwrap();
    let mcap = dir.join("ep.mcap");
    let s = record_episode(&RecordEpisode { checkpoint: ck, env_id: "CartPole-v1".into(), seed: 1, out: mcap.clone(), max_steps: None, goal: None }).unwrap();
    let v: serde_json::Value = serde_json::from_str(&python(READ_MCAP, &mcap)).unwrap();
    assert_eq!(v["topics"]["/episode/step"], s.steps);
    for t in ["/episode/meta", "/episode/reset", "/episode/summary"] {
        assert_eq!(v["topics"][t], 1, "{v}");
    }
    assert_eq!(v["schemas"]["/episode/step"], serde_json::json!(["devvfs.EpisodeStep", "jsonschema", "json"]));
    assert_eq!(v["return"].as_f64().unwrap(), s.episode_return);
    assert_eq!(v["env"], "CartPole-v1");
    assert_eq!(v["metadata"], serde_json::json!(["devvfs.recording"]));
    assert_eq!(v["compression"], serde_json::json!(["zstd"]));
    std::fs::remove_dir_all(&dir).unwrap();
}

const READ_EVENTS: &str = r#"
import sys, json, struct
from tensorboardX.proto import event_pb2
from tensorboardX.record_writer import masked_crc32c
out = []
data = open(sys.argv[1], "rb").read()
i = 0
while i < len(data):
    header = data[i:i + 8]
    (n,) = struct.unpack("<Q", header)
    (crc,) = struct.unpack("<I", data[i + 8:i + 12])
    assert crc == masked_crc32c(header), "length crc"
    body = data[i + 12:i + 12 + n]
    (crc,) = struct.unpack("<I", data[i + 12 + n:i + 16 + n])
    assert crc == masked_crc32c(body), "data crc"
    e = event_pb2.Event.FromString(body)
    out.append({"step": e.step, "version": e.file_version, "values": [[v.tag, v.simple_value] for v in e.summary.value]})
    i += 16 + n
print(json.dumps(out))
"#;

#[test]
fn tensorboardx_reads_an_event_file() {
    let dir = std::env::temp_dir().join(format!("devvfs-py-events-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut w = MetricsWriter::create(&dir).unwrap();
    w.write(5, &[("charts/return", 1.5), ("loss", -0.25)]).unwrap();
    w.write(1 << 40, &[("charts/return", 2.0)]).unwrap();
    w.flush().unwrap();
    let v: serde_json::Value = serde_json::from_str(&python(READ_EVENTS, w.events_path())).unwrap();
    assert_eq!(
        v,
        serde_json::json!([
            {"step": 0, "version": "brain.Event:2", "values": []},
            {"step": 5, "version": "", "values": [["charts/return", 1.5], ["loss", -0.25]]},
            {"step": 1u64 << 40, "version": "", "values": [["charts/return", 2.0]]},
        ])
    );
    drop(w);
    std::fs::remove_dir_all(&dir).unwrap();
}

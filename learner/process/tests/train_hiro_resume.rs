//! `devvfs-train-hiro --resume`: a run stopped after its checkpoint and resumed with a larger
//! budget continues exactly, its progress lines the same as a run that was never stopped.

use std::path::Path;
use std::process::Command;

fn hiro(out: &Path, steps: &str, resume: bool) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_devvfs-train-hiro"));
    c.args(["--env", "LunarLanderHard-Distance-v0", "--seed", "3", "--steps", steps, "--eval-episodes", "0", "--hiro-json", r#"{"rollout_length": 256}"#, "--out"]).arg(out);
    if resume {
        c.arg("--resume");
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn lines(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("progress.jsonl")).unwrap().lines().map(str::to_string).collect()
}

#[test]
fn a_resumed_hiro_run_continues_exactly() {
    let dir = std::env::temp_dir().join(format!("devvfs-train-hiro-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    hiro(&whole, "1024", false);
    hiro(&parts, "512", false);
    assert_eq!(lines(&parts).len(), 2);
    hiro(&parts, "1024", true);
    let (a, b) = (lines(&whole), lines(&parts));
    assert_eq!(a.len(), 4, "{a:?}");
    assert_eq!(a, b, "the resumed run's progress is the uninterrupted run's");
    // Resuming a finished run trains nothing more.
    hiro(&parts, "1024", true);
    assert_eq!(lines(&parts), a);
    let _ = std::fs::remove_dir_all(&dir);
}

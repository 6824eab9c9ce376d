//! The committed Humanoid postures (configs/postures/*.json, docs/img/postures/*.png): each file
//! loads, is a valid state, stays put for 2 s the way its support says (no control for a
//! passive one, the stored motor PD for a held one) and reproduces the checks it records; the
//! pictures are what the states draw; `devvfs-postures generate` remakes the files exactly.

use devvfs_envs::mujoco::postures::{
    self, check_rest, load_from, PostureError, PostureNoise, Support, NAMES, NQ, NV, PICTURE_PANEL,
    RELEVANT_QPOS, REST_TOLERANCE,
};
use devvfs_core::fixtures::Picture;
use devvfs_envs::rng::NumpyRng;
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("devvfs-postures-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn every_posture_loads_as_a_valid_state() {
    let all = postures::all().unwrap();
    assert_eq!(all.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), NAMES);
    for p in &all {
        assert_eq!(p.qpos.len(), NQ, "{}", p.name);
        assert_eq!(p.qvel.len(), NV, "{}", p.name);
        assert!(p.qpos.iter().all(|v| v.is_finite()), "{}", p.name);
        assert!(p.qvel.iter().all(|&v| v == 0.0), "{}: not at zero velocity", p.name);
        let norm = p.qpos[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9, "{}: quaternion norm {norm}", p.name);
        assert_eq!(p.rest_check.tolerance, REST_TOLERANCE, "{}", p.name);
        assert_eq!(p.generator.tool, "devvfs-postures");
    }
    // Lowest to highest, as the developmental sequence rises (kneel and lunge share a height).
    let z: Vec<f64> = all.iter().map(|p| p.torso_height()).collect();
    assert!(z[0] < 0.1 && z[1] < z[2] && z[2] < z[3] && z[4] < z[5] && z[5] > 1.2, "torso heights {z:?}");
}

#[test]
fn every_posture_stays_put_and_reproduces_its_checks() {
    for p in postures::all().unwrap() {
        let (rest, held) = p.check().unwrap();
        // The same run gives the same figures as the file records.
        assert_eq!(rest, p.rest_check, "{}: the no-control check differs from the file", p.name);
        assert_eq!(held, p.held_check, "{}: the held check differs from the file", p.name);
        assert!(p.stays_put(), "{}: {:?} but moves in its check: {rest:?} {held:?}", p.name, p.support);
        if p.support == Support::Passive {
            assert!(rest.passed, "{}: passive but moves without control: {rest:?}", p.name);
        }
        assert!(held.passed, "{}: moves under its controller: {held:?}", p.name);
        assert!(p.hold.max_ctrl_at_rest <= 0.4 + 1e-12, "{}: needs more than the motors' range", p.name);
    }
    // Only prone rests without control; the others sag at once (the rag-doll finding).
    let passive: Vec<String> =
        postures::all().unwrap().into_iter().filter(|p| p.support == Support::Passive).map(|p| p.name).collect();
    assert_eq!(passive, ["prone"]);
}

#[test]
fn checks_are_deterministic_and_measure_motion() {
    let p = load_from(&postures::postures_dir(), "kneel").unwrap();
    let a = check_rest(&p.qpos, &p.qvel, None, &REST_TOLERANCE).unwrap();
    let b = check_rest(&p.qpos, &p.qvel, None, &REST_TOLERANCE).unwrap();
    assert_eq!(a, b);
    // 2 s at 0.003 s per step, rounded up.
    assert_eq!(a.steps, 667);
    // Without its motors the kneel falls: the check sees it.
    assert!(!a.passed && a.within_tolerance_s < 0.5 && a.max_torso_height_change_m > 0.3, "{a:?}");
}

#[test]
fn pictures_are_what_the_states_draw() {
    for p in postures::all().unwrap() {
        let path = postures::pictures_dir().join(format!("{}.png", p.name));
        let picture = Picture::read_png(&path);
        let (w, h) = picture.size();
        assert_eq!((w, h), (3 * PICTURE_PANEL + 12, PICTURE_PANEL), "{}", path.display());
        assert!(!picture.alpha, "{}: an RGBA picture, expected RGB", path.display());
        // Not blank: the figure's skin colour (geom rgba 0.8, 0.6, 0.4, shaded) fills a good part
        // of each of the three views.
        for view in 0..3 {
            let x0 = view * (PICTURE_PANEL + 6);
            let skin = (0..h)
                .flat_map(|y| (x0..x0 + PICTURE_PANEL).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    let [r, g, b] = picture.pixel(x, y).map(i32::from);
                    r > g + 20 && g > b + 20
                })
                .count();
            assert!(skin > 400, "{}: view {view} has only {skin} figure pixels", path.display());
        }
        // And exactly the picture the stored state draws now (else: devvfs-postures draw).
        let canvas = p.picture(PICTURE_PANEL).unwrap();
        let same = (0..h).all(|y| (0..w).all(|x| canvas.pixel(x, y) == picture.pixel(x, y)));
        assert!(same, "{} is not what the posture draws; run devvfs-postures draw", path.display());
    }
}

#[test]
fn goal_vector_distance_and_noise() {
    let stand = postures::load("stand").unwrap();
    let kneel = postures::load("kneel").unwrap();
    let goal = stand.goal_vector();
    assert_eq!(goal[0], stand.torso_height());
    assert_eq!(goal[1..], stand.qpos[7..18]);
    assert_eq!(stand.relevant_distance(&stand.qpos), 0.0);
    let d = stand.relevant_distance(&kneel.qpos);
    let by_hand = RELEVANT_QPOS.iter().map(|&i| (kneel.qpos[i] - stand.qpos[i]).powi(2)).sum::<f64>().sqrt();
    assert_eq!(d, by_hand);
    assert!(d > 1.0, "kneel to stand is far: {d}");

    let mut rng = NumpyRng::from_seed(3);
    let (q, v) = kneel.perturbed_state(&PostureNoise::default(), &mut rng);
    assert_eq!((q, v), (kneel.qpos.clone(), kneel.qvel.clone()));
    let noise = PostureNoise { joint_angle_rad: 0.1, joint_velocity: 0.5 };
    let (q, v) = kneel.perturbed_state(&noise, &mut rng);
    for i in 0..NQ {
        let moved = (q[i] - kneel.qpos[i]).abs();
        if RELEVANT_QPOS[1..].contains(&i) {
            assert!(moved <= 0.1 && moved > 0.0, "qpos[{i}] moved {moved}");
        } else {
            assert_eq!(moved, 0.0, "qpos[{i}] (root, arms) must not move");
        }
    }
    assert!(v.iter().all(|x| x.abs() <= 0.5) && v.iter().filter(|x| **x != 0.0).count() == 11);
}

#[test]
fn bad_files_are_errors_not_panics() {
    let dir = scratch("bad");
    assert!(matches!(load_from(&dir, "kneel"), Err(PostureError::Io { .. })));
    std::fs::write(dir.join("kneel.json"), "{ not json").unwrap();
    assert!(matches!(load_from(&dir, "kneel"), Err(PostureError::Json { .. })));
    let mut p = postures::load("kneel").unwrap();
    p.qpos[3] = 2.0;
    std::fs::write(dir.join("kneel.json"), serde_json::to_string(&p).unwrap()).unwrap();
    let e = load_from(&dir, "kneel").unwrap_err();
    assert!(e.to_string().contains("quaternion"), "{e}");
    assert!(p.save_to(&dir).is_err(), "an invalid posture must not be written");
    let p = postures::load("crawl").unwrap();
    std::fs::write(dir.join("kneel.json"), serde_json::to_string(&p).unwrap()).unwrap();
    let e = load_from(&dir, "kneel").unwrap_err();
    assert!(e.to_string().contains("holds posture \"crawl\""), "{e}");
    let mut p = postures::load("prone").unwrap();
    p.qvel.pop();
    assert!(matches!(p.validate(), Err(PostureError::Invalid { .. })));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_tool_remakes_the_files_exactly() {
    // Two of the six (the others take longer; `devvfs-postures check` covers all).
    let dir = scratch("remake");
    let out = Command::new(env!("CARGO_BIN_EXE_devvfs-postures"))
        .args(["generate", "--out"])
        .arg(&dir)
        .arg("--pictures")
        .arg(dir.join("img"))
        .args(["prone", "lunge"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for name in ["prone", "lunge"] {
        let made = std::fs::read_to_string(postures::path_in(&dir, name)).unwrap();
        let committed = std::fs::read_to_string(postures::path_in(&postures::postures_dir(), name)).unwrap();
        assert_eq!(made, committed, "{name}: the tool no longer makes the committed file");
        let picture = std::fs::read(dir.join("img").join(format!("{name}.png"))).unwrap();
        let committed = std::fs::read(postures::pictures_dir().join(format!("{name}.png"))).unwrap();
        assert_eq!(picture, committed, "{name}: picture");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_devvfs-postures")).args(["generate", "sit"]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("unknown posture"));
    let _ = std::fs::remove_dir_all(&dir);
}

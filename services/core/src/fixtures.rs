//! Synthetic data for tests (feature `fixtures`; every crate's tests share these instead of
//! building their own): rollouts, transition batches, and what a test checks in a picture.

use std::collections::HashMap;
use std::path::Path;

use crate::actions::Actions;
use crate::canvas::{Canvas, Rgb};
use crate::rollout::Rollout;
use crate::transitions::{Transition, TransitionBatch};

/// A one-environment rollout of the given rewards, values and ends (a test fixture, also
/// used by the selector's SMDP GAE tests).
pub fn one_env(rewards: &[f32], values: &[f32], term: &[bool], trunc: &[bool], tv: &[f32], last: f32) -> Rollout {
    let t = rewards.len();
    Rollout {
        num_envs: 1,
        num_steps: t,
        obs_dim: 1,
        obs: vec![0.0; t],
        actions: Actions::Discrete(vec![0; t]),
        log_probs: vec![0.0; t],
        values: values.to_vec(),
        rewards: rewards.to_vec(),
        terminated: term.to_vec(),
        truncated: trunc.to_vec(),
        truncation_values: tv.to_vec(),
        last_values: vec![last],
        policy_version: 0,
        intrinsic: None,
    }
}

/// A well-formed rollout of `num_envs` x `num_steps` steps of `obs_dim`-wide observations
/// from policy `version`, with two discrete actions (a CartPole-like run): observations,
/// actions and values vary with the position and episodes end here and there (a truncation
/// with its bootstrap value too), so a carrier that drops, reorders or cuts anything shows in
/// a comparison. Spoil one field to make a malformed one.
pub fn rollout(num_envs: usize, num_steps: usize, obs_dim: usize, version: u64) -> Rollout {
    let k = num_envs * num_steps;
    let truncated: Vec<bool> = (0..k).map(|x| x % 11 == 10).collect();
    Rollout {
        num_envs,
        num_steps,
        obs_dim,
        obs: (0..k * obs_dim).map(|x| (x % 101) as f32 * 0.01).collect(),
        actions: Actions::Discrete((0..k).map(|x| (x % 2) as u32).collect()),
        log_probs: vec![-0.7; k],
        values: (0..k).map(|x| (x % 13) as f32 * 0.1).collect(),
        rewards: vec![1.0; k],
        terminated: (0..k).map(|x| x % 7 == 6).collect(),
        truncation_values: truncated.iter().map(|&t| if t { 0.25 } else { 0.0 }).collect(),
        truncated,
        last_values: vec![0.5; num_envs],
        policy_version: version,
        intrinsic: None,
    }
}

/// `k` well-formed transitions of `obs_dim`-wide observations from Q-network `version`, with
/// actions in `0..n_actions`: every field varies with the position (options of 1 to 4 steps,
/// terminations and truncations here and there). No episode returns.
pub fn transitions(k: usize, obs_dim: usize, n_actions: u32, version: u64) -> TransitionBatch {
    let mut b = TransitionBatch::new(obs_dim, version);
    for i in 0..k {
        let obs: Vec<f32> = (0..obs_dim).map(|j| (i * obs_dim + j) as f32 * 0.25).collect();
        let next_obs: Vec<f32> = obs.iter().map(|x| x + 1.0).collect();
        let t = Transition { obs: &obs, action: i as u32 % n_actions, reward: i as f32 - 0.5, next_obs: &next_obs, terminated: i % 5 == 4, tau: 1 + (i % 4) as u32 };
        b.push(&t, i % 7 == 6);
    }
    b
}

/// A picture as a test inspects it: its pixels and how often each colour occurs.
#[derive(Clone)]
pub struct Picture {
    pub canvas: Canvas,
    /// Whether the PNG it was read from had an alpha channel (dropped); false for a canvas.
    pub alpha: bool,
    counts: HashMap<Rgb, usize>,
}

impl Picture {
    /// The colours of `canvas`, counted.
    pub fn of(canvas: &Canvas) -> Picture {
        let mut counts = HashMap::new();
        for y in 0..canvas.height {
            for x in 0..canvas.width {
                *counts.entry(canvas.pixel(x, y)).or_insert(0) += 1;
            }
        }
        Picture { canvas: canvas.clone(), alpha: false, counts }
    }

    /// Decodes the 8-bit RGB or RGBA PNG at `path` (alpha dropped); panics, naming the file,
    /// where it is missing or not such a PNG.
    pub fn read_png(path: &Path) -> Picture {
        let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap_or_else(|e| panic!("{} is not a PNG: {e}", path.display()));
        let mut buf = vec![0; reader.output_buffer_size().expect("a PNG that fits in memory")];
        let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let channels = match (info.color_type, info.bit_depth) {
            (png::ColorType::Rgb, png::BitDepth::Eight) => 3,
            (png::ColorType::Rgba, png::BitDepth::Eight) => 4,
            other => panic!("{}: a {other:?} PNG, expected 8-bit RGB or RGBA", path.display()),
        };
        let (w, h) = (info.width as usize, info.height as usize);
        let mut canvas = Canvas::new(w, h, [0, 0, 0]);
        for y in 0..h {
            let row = &buf[y * info.line_size..];
            for x in 0..w {
                let p = &row[x * channels..];
                canvas.put(x as i64, y as i64, [p[0], p[1], p[2]]);
            }
        }
        Picture { alpha: channels == 4, ..Picture::of(&canvas) }
    }

    pub fn size(&self) -> (usize, usize) {
        (self.canvas.width, self.canvas.height)
    }

    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        self.canvas.pixel(x, y)
    }

    /// How many distinct colours the picture has.
    pub fn colours(&self) -> usize {
        self.counts.len()
    }

    /// How many pixels have colour `c`.
    pub fn count(&self, c: Rgb) -> usize {
        self.counts.get(&c).copied().unwrap_or(0)
    }

    /// The most common colour.
    pub fn background(&self) -> Rgb {
        self.counts.iter().max_by_key(|(c, n)| (**n, **c)).map(|(c, _)| *c).unwrap_or_default()
    }

    /// The fraction of pixels not of the background colour: how much is drawn.
    pub fn drawn(&self) -> f64 {
        let total = self.canvas.width * self.canvas.height;
        if total == 0 {
            return 0.0;
        }
        1.0 - self.count(self.background()) as f64 / total as f64
    }
}

/// Reads the PNG at `path` and checks that it is a picture of something: `size` (width,
/// height), at least `colours` colours, more than 0.5% of it off the background, and each
/// `((x, y), colour)` of `known`. Returns it for more checks; panics naming the file.
pub fn assert_png(path: &Path, size: (usize, usize), colours: usize, known: &[((usize, usize), Rgb)]) -> Picture {
    let p = Picture::read_png(path);
    assert_eq!(p.size(), size, "{}: {p:?}", path.display());
    assert!(p.colours() >= colours && p.drawn() > 0.005, "{}: {p:?}, expected at least {colours} colours and more than 0.5% drawn", path.display());
    for &((x, y), c) in known {
        assert_eq!(p.pixel(x, y), c, "{} at ({x}, {y})", path.display());
    }
    p
}

impl std::fmt::Debug for Picture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (w, h) = self.size();
        write!(f, "Picture {{ {w}x{h}, {} colours, background {:?}, {:.1}% drawn }}", self.colours(), self.background(), 100.0 * self.drawn())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `c` saved as `NAME.png` in a temporary folder of this process.
    fn saved(c: &Canvas, name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("devvfs-fixtures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.png"));
        c.save_png(&path).unwrap();
        path
    }

    #[test]
    fn a_picture_reads_back_from_its_png() {
        let mut c = Canvas::new(30, 20, [255, 255, 255]);
        c.fill_polygon(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)], [10, 20, 30]);
        c.put(29, 19, [1, 2, 3]);
        let p = Picture::read_png(&saved(&c, "drawn"));
        assert_eq!((p.size(), p.alpha), ((30, 20), false));
        assert_eq!((p.pixel(5, 5), p.pixel(29, 19), p.pixel(20, 5)), ([10, 20, 30], [1, 2, 3], [255, 255, 255]));
        assert_eq!((p.colours(), p.count([10, 20, 30]), p.background()), (3, 100, [255, 255, 255]));
        assert!((p.drawn() - 101.0 / 600.0).abs() < 1e-12, "{p:?}");
        assert_png(&saved(&c, "drawn"), (30, 20), 3, &[((0, 0), [10, 20, 30])]);
        let blank = saved(&Canvas::new(30, 20, [255, 255, 255]), "blank");
        assert!(std::panic::catch_unwind(|| assert_png(&blank, (30, 20), 1, &[])).is_err(), "a blank picture is refused");
        let _ = std::fs::remove_dir_all(blank.parent().unwrap());
    }

    #[test]
    fn synthetic_batches_are_well_formed() {
        let r = rollout(3, 5, 2, 4);
        assert_eq!((r.obs.len(), r.values.len(), r.last_values.len(), r.policy_version), (30, 15, 3, 4));
        assert!(matches!(&r.actions, Actions::Discrete(a) if a.len() == 15 && a.iter().all(|&x| x < 2)));
        assert!(r.terminated.iter().any(|&t| t) && r.truncated.iter().any(|&t| t));
        r.validate(1, true).unwrap();
        let b = transitions(12, 3, 2, 7);
        assert_eq!((b.len(), b.obs.len(), b.next_obs.len(), b.policy_version), (12, 36, 36, 7));
        assert!(b.actions.iter().all(|&a| a < 2) && b.taus.iter().all(|&t| t >= 1) && b.episode_returns.is_empty());
    }
}

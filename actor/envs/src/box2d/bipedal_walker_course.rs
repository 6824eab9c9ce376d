//! The thesis's BipedalWalker terrains (section 6.1.1): grass (a low overhang above flat ground
//! that the walker must crouch under), stairs (steps up, then down to the ground) and the course
//! (the overhang, a gap, the stairs). Each is BipedalWalker-v3's own code on another
//! [`Scene`] (Gymnasium's physics, the 24-dim observation, the 4 torques).
//!
//! `BipedalWalkerGrass-v0`, `BipedalWalkerStairs-v0` and `BipedalWalkerCourse-v0` keep
//! Gymnasium's reward and termination as they are (touching the overhang with the hull is a fall,
//! as touching the ground is): they are the terrain alone. The tasks trained on them are in
//! `bipedal_walker_tasks.rs`. Lengths are Box2D's world units (the viewport is 20 x 13.33; 30
//! pixels each); x is measured from the terrain's left end, where Gymnasium's is, so the walker
//! starts at [`INIT_X`] (4.67). The thesis gives no geometry; the defaults and their reasons are
//! in docs/DECISIONS.md ("BipedalWalker variants").

use super::bipedal_walker::{
    BipedalWalker, BipedalWalkerConfig, Scene, SceneBody, HULL_AHEAD, HULL_BEHIND, INIT_X, TERRAIN_END_X,
    TERRAIN_HEIGHT, TERRAIN_STEP,
};
use crate::{EnvError, TimeLimit};
use serde::{Deserialize, Serialize};

/// The bare variants' episode limit: BipedalWalker-v3's.
pub const VARIANT_MAX_EPISODE_STEPS: u64 = 1600;
/// The overhang's colours in pictures (a dark hedge green: the thesis's "grass").
pub const OVERHANG_FILL: [u8; 3] = [40, 90, 30];
pub const OVERHANG_OUTLINE: [u8; 3] = [20, 50, 15];
/// The stairs' colours in pictures (sandstone).
pub const STAIRS_FILL: [u8; 3] = [170, 150, 120];
pub const STAIRS_OUTLINE: [u8; 3] = [90, 75, 55];

/// Which obstacles a terrain has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Terrain {
    /// The overhang at `overhang_x`.
    Grass,
    /// The stairs at `stairs_x`.
    Stairs,
    /// The overhang at `overhang_x`, then, `stairs_gap` after its far edge, the stairs.
    Course,
}

impl Terrain {
    pub const ALL: [Terrain; 3] = [Terrain::Grass, Terrain::Stairs, Terrain::Course];

    /// The bare variant's id.
    pub fn id(self) -> &'static str {
        match self {
            Terrain::Grass => "BipedalWalkerGrass-v0",
            Terrain::Stairs => "BipedalWalkerStairs-v0",
            Terrain::Course => "BipedalWalkerCourse-v0",
        }
    }
}

/// Where a terrain's obstacles lie along x, and where it is complete.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The overhang's near and far edge.
    pub overhang: Option<(f64, f64)>,
    /// The first step's near edge and the last step's far edge.
    pub stairs: Option<(f64, f64)>,
    /// The hull's origin is here when all of the hull is past the last obstacle's far edge: the
    /// terrain is complete (a task's success), and progress is the hull's x over this.
    pub finish_x: f64,
}

/// The terrains' geometry (the keyword arguments every variant and task takes). The thesis gives
/// none; the defaults are docs/DECISIONS.md's ("BipedalWalker variants").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CourseConfig {
    /// Flat ground at Gymnasium's start height (3.33); false: Gymnasium's gentle hills (the
    /// obstacles still stand at 3.33, so they may sink into or float above a hill).
    pub flat_ground: bool,
    /// false: no overhang and no stairs (with `flat_ground` false: BipedalWalker-v3 itself).
    pub obstacles: bool,
    /// The overhang: from `overhang_x` to `overhang_x + overhang_length`, its underside
    /// `overhang_clearance` above the ground, `overhang_thickness` thick.
    pub overhang_x: f64,
    pub overhang_length: f64,
    pub overhang_clearance: f64,
    pub overhang_thickness: f64,
    /// The stairs terrain's first step (the course's is `stairs_gap` after the overhang).
    pub stairs_x: f64,
    pub stairs_gap: f64,
    /// `stair_count` steps up, each `stair_rise` higher and `stair_run` long (the last is the
    /// top), then, with `stairs_down`, `stair_count - 1` steps back down to the ground.
    pub stair_count: u32,
    pub stair_rise: f64,
    pub stair_run: f64,
    pub stairs_down: bool,
}

impl Default for CourseConfig {
    fn default() -> Self {
        CourseConfig {
            flat_ground: true,
            obstacles: true,
            overhang_x: 9.0,
            overhang_length: 6.0,
            overhang_clearance: 2.1,
            overhang_thickness: 1.0,
            stairs_x: 9.0,
            stairs_gap: 4.0,
            stair_count: 3,
            // 0.3 high (Gymnasium's hardcore stairs rise one terrain step, 0.467): with Table
            // D.1's PPO at Table 6.1's 1.5M steps the stairs skill climbed none of 10 episodes at
            // 0.467 (every walker tripped over the first step) and 17 and 13 of 20 at 0.3 (seeds
            // 1, 2); lower rises (0.25, 0.2) did not do better (docs/DECISIONS.md). Treads four
            // terrain steps long, as Gymnasium's.
            stair_rise: 0.3,
            stair_run: 4.0 * TERRAIN_STEP,
            stairs_down: true,
        }
    }
}

impl CourseConfig {
    /// The stairs' length along x.
    fn stairs_length(&self) -> f64 {
        let treads = if self.stairs_down { 2 * self.stair_count - 1 } else { self.stair_count };
        treads as f64 * self.stair_run
    }

    /// Where `terrain`'s obstacles lie (as if `obstacles` were true: the finish line stays put).
    pub fn layout(&self, terrain: Terrain) -> Layout {
        let overhang = (self.overhang_x, self.overhang_x + self.overhang_length);
        let stairs_at = |x: f64| (x, x + self.stairs_length());
        let (overhang, stairs) = match terrain {
            Terrain::Grass => (Some(overhang), None),
            Terrain::Stairs => (None, Some(stairs_at(self.stairs_x))),
            Terrain::Course => (Some(overhang), Some(stairs_at(overhang.1 + self.stairs_gap))),
        };
        let end = stairs.or(overhang).map_or(INIT_X, |o| o.1);
        Layout { overhang, stairs, finish_x: end + HULL_BEHIND }
    }

    /// Finite, positive sizes; obstacles ahead of the walker's start and complete before
    /// Gymnasium's end of the terrain.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |m: String| Err(EnvError::Config(m));
        let lengths = [
            ("overhang_length", self.overhang_length),
            ("overhang_clearance", self.overhang_clearance),
            ("overhang_thickness", self.overhang_thickness),
            ("stairs_gap", self.stairs_gap),
            ("stair_rise", self.stair_rise),
            ("stair_run", self.stair_run),
        ];
        for (name, v) in lengths {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} is {v}; it must be positive"));
            }
        }
        let nose = INIT_X + HULL_AHEAD;
        for (name, v) in [("overhang_x", self.overhang_x), ("stairs_x", self.stairs_x)] {
            if !(v.is_finite() && v > nose) {
                return bad(format!("{name} is {v}; it must lie ahead of the walker's nose at the start ({nose:.2})"));
            }
        }
        if !(1..=20).contains(&self.stair_count) {
            return bad(format!("stair_count is {}; it must be 1 to 20", self.stair_count));
        }
        let ceiling = 2.0 * TERRAIN_HEIGHT;
        let stairs_top = self.stair_count as f64 * self.stair_rise;
        if self.overhang_clearance + self.overhang_thickness > ceiling || stairs_top > ceiling {
            return bad(format!("the overhang's top and the stairs' top must be within {ceiling:.2} of the ground"));
        }
        for terrain in Terrain::ALL {
            let finish = self.layout(terrain).finish_x;
            if finish >= TERRAIN_END_X {
                return bad(format!(
                    "{} ends at x {finish:.2}, past Gymnasium's end of the terrain ({TERRAIN_END_X:.2})",
                    terrain.id()
                ));
            }
        }
        Ok(())
    }

    /// The static bodies of `terrain`: the overhang, then the steps from the first.
    pub fn bodies(&self, terrain: Terrain) -> Vec<SceneBody> {
        if !self.obstacles {
            return Vec::new();
        }
        let g = TERRAIN_HEIGHT;
        let rect = |x0: f64, x1: f64, y0: f64, y1: f64| [[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
        let layout = self.layout(terrain);
        let mut bodies = Vec::new();
        if let Some((x0, x1)) = layout.overhang {
            let y0 = g + self.overhang_clearance;
            bodies.push(SceneBody {
                polygon: rect(x0, x1, y0, y0 + self.overhang_thickness),
                fill: OVERHANG_FILL,
                outline: OVERHANG_OUTLINE,
            });
        }
        if let Some((x0, _)) = layout.stairs {
            let n = self.stair_count as usize;
            let treads = if self.stairs_down { 2 * n - 1 } else { n };
            for j in 0..treads {
                let steps_up = if j < n { j + 1 } else { 2 * n - 1 - j };
                let x = x0 + j as f64 * self.stair_run;
                bodies.push(SceneBody {
                    polygon: rect(x, x + self.stair_run, g, g + steps_up as f64 * self.stair_rise),
                    fill: STAIRS_FILL,
                    outline: STAIRS_OUTLINE,
                });
            }
        }
        bodies
    }

    /// `terrain`'s scene.
    pub fn scene(&self, terrain: Terrain) -> Result<Scene, EnvError> {
        self.validate()?;
        let scene = Scene { flat_ground: self.flat_ground, bodies: self.bodies(terrain) };
        scene.validate()?;
        Ok(scene)
    }

    /// The bare variant of `terrain` under `id` (its own, or a task's), without a time limit.
    pub fn build(&self, terrain: Terrain, id: &'static str) -> Result<BipedalWalker, EnvError> {
        BipedalWalker::with_scene(BipedalWalkerConfig { hardcore: false }, self.scene(terrain)?, id)
    }

    /// The bare variant as `make` builds it: in BipedalWalker-v3's 1600-step `TimeLimit`.
    pub fn make(&self, terrain: Terrain) -> Result<TimeLimit<BipedalWalker>, EnvError> {
        Ok(TimeLimit::new(self.build(terrain, terrain.id())?, VARIANT_MAX_EPISODE_STEPS))
    }
}

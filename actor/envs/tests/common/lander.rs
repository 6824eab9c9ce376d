//! Gymnasium's scripted pilot for the discrete LunarLander (`heuristic` in lunar_lander.py), and
//! the same pilot aimed at any point (the hard variant's tasks fly to goals off the pad).

/// Gymnasium's gains: the angle aimed at is `0.5 * x error + 1.0 * x velocity`.
pub const GYMNASIUM_GAINS: (f64, f64) = (0.5, 1.0);

/// Gymnasium's `heuristic` aimed at `target` (observation x, y), the angle aimed at being
/// `gains.0 * x error + gains.1 * x velocity`. Landing (`land` true): Gymnasium's descent (hover
/// height 0.55 |x error| above the target), engines cut on touchdown. Flying: hover just above
/// the target's height (Gymnasium's bang-bang hover settles 0.1 below its aim).
pub fn heuristic_to(s: &[f32; 8], target: (f64, f64), gains: (f64, f64), land: bool) -> u32 {
    let s = s.map(f64::from);
    let ex = s[0] - target.0;
    let angle_targ = (ex * gains.0 + s[2] * gains.1).clamp(-0.4, 0.4);
    let hover_targ = if land { 0.55 * ex.abs() + target.1 } else { target.1 + 0.1 };
    let mut angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
    let mut hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
    if land && (s[6] != 0.0 || s[7] != 0.0) {
        angle_todo = 0.0;
        hover_todo = -s[3] * 0.5;
    }
    if hover_todo > angle_todo.abs() && hover_todo > 0.05 {
        2
    } else if angle_todo < -0.05 {
        3
    } else if angle_todo > 0.05 {
        1
    } else {
        0
    }
}

/// Gymnasium's `heuristic` itself: landing on the pad (the observation's origin).
pub fn heuristic(s: &[f32; 8]) -> u32 {
    heuristic_to(s, (0.0, 0.0), GYMNASIUM_GAINS, true)
}

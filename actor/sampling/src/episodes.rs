//! Training-episode bookkeeping for every loop that steps a `VecEnv` (the PPO collector, the
//! DDQN and selector trainers, HIRO-PPO): each environment's return and length so far, the
//! episodes finished, and the last [`WINDOW`] returns that progress reports average.

use std::collections::VecDeque;

/// Finished episodes whose returns the recent mean averages.
pub const WINDOW: usize = 100;

/// The episodes of `returns.len()` environments stepped together.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeWindow {
    /// Per environment, the return of the episode under way.
    pub returns: Vec<f64>,
    /// Per environment, the steps of the episode under way.
    pub lengths: Vec<u64>,
    /// Returns of the last (up to) [`WINDOW`] finished episodes, oldest first.
    pub recent: VecDeque<f64>,
    /// Episodes finished.
    pub episodes: u64,
}

impl EpisodeWindow {
    pub fn new(num_envs: usize) -> Self {
        EpisodeWindow { returns: vec![0.0; num_envs], lengths: vec![0; num_envs], recent: VecDeque::new(), episodes: 0 }
    }

    /// Adds environment `i`'s reward of one step; `done` (terminated or truncated) ends its
    /// episode, whose return joins the window.
    pub fn step(&mut self, i: usize, reward: f64, done: bool) {
        self.returns[i] += reward;
        self.lengths[i] += 1;
        if done {
            self.episodes += 1;
            self.recent.push_back(self.returns[i]);
            if self.recent.len() > WINDOW {
                self.recent.pop_front();
            }
            self.returns[i] = 0.0;
            self.lengths[i] = 0;
        }
    }

    /// Mean return of the last (up to) [`WINDOW`] finished episodes; `None` before the first.
    pub fn mean_recent_return(&self) -> Option<f64> {
        (!self.recent.is_empty()).then(|| self.recent.iter().sum::<f64>() / self.recent.len() as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_end_into_a_window_of_the_last_hundred() {
        let mut w = EpisodeWindow::new(2);
        assert_eq!(w.mean_recent_return(), None);
        w.step(0, 1.0, false);
        w.step(1, 5.0, true);
        w.step(0, 2.0, true);
        assert_eq!((w.episodes, w.mean_recent_return(), w.returns.clone(), w.lengths.clone()), (2, Some(4.0), vec![0.0, 0.0], vec![0, 0]));
        for _ in 0..150 {
            w.step(1, 10.0, true);
        }
        assert_eq!((w.recent.len(), w.mean_recent_return()), (WINDOW, Some(10.0)));
    }
}

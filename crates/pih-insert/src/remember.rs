//! An estimator that remembers its answers, so that experiments over the same trials (the same
//! seed, other controllers or policies) look at each trial's scene once.
//!
//! A trial's estimate depends only on its placement and on the trial's random stream at the
//! moment the estimator is asked (see [`crate::plan_trial`]): neither the controller nor the
//! policy enters it. [`Remembering`] keys each answer on exactly that (the stream's seed, stream
//! number and position, and the placement's bits) and, on a repeat, returns the stored answer and
//! moves the stream to where the inner estimator left it. A repeat is therefore indistinguishable
//! from asking again, bit for bit; for the camera estimator it skips the rendering and the
//! detection, which is most of a trial's planning.

use std::collections::HashMap;
use std::sync::Mutex;

use rand_chacha::ChaCha8Rng;

use crate::error::InsertError;
use crate::estimator::{HoleEstimate, HoleEstimator, Placement};

/// Everything an answer depends on: the stream (seed, number, position in words) and the
/// placement's bit patterns.
type Key = ([u8; 32], u64, u128, [u64; 3]);

/// What the inner estimator answered, and where it left the stream.
#[derive(Debug, Clone, Copy)]
struct Answer {
    estimate: Option<HoleEstimate>,
    word_pos: u128,
}

/// Wraps an estimator and remembers every answer it gave (errors are not remembered).
///
/// Its memory grows by one small entry per distinct trial; build one per batch of experiments
/// over the same trials rather than one for a program's lifetime.
pub struct Remembering<E> {
    inner: E,
    answers: Mutex<HashMap<Key, Answer>>,
}

impl<E: HoleEstimator> Remembering<E> {
    /// `inner`, remembering its answers.
    pub fn new(inner: E) -> Self {
        Self {
            inner,
            answers: Mutex::new(HashMap::new()),
        }
    }

    /// How many answers it holds.
    pub fn remembered(&self) -> usize {
        self.answers.lock().map_or(0, |a| a.len())
    }
}

fn key(placement: &Placement, rng: &ChaCha8Rng) -> Key {
    (
        rng.get_seed(),
        rng.get_stream(),
        rng.get_word_pos(),
        [
            placement.x_m.to_bits(),
            placement.y_m.to_bits(),
            placement.yaw_rad.to_bits(),
        ],
    )
}

impl<E: HoleEstimator> HoleEstimator for Remembering<E> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn estimate(
        &self,
        placement: &Placement,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<HoleEstimate>, InsertError> {
        let key = key(placement, rng);
        // The lock is held only to look up and to store: two threads asking the same new
        // question both compute it (and agree), rather than one waiting on the other's frame.
        let known = self.answers.lock().ok().and_then(|a| a.get(&key).copied());
        if let Some(answer) = known {
            rng.set_word_pos(answer.word_pos);
            return Ok(answer.estimate);
        }
        let estimate = self.inner.estimate(placement, rng)?;
        if let Ok(mut answers) = self.answers.lock() {
            answers.insert(
                key,
                Answer {
                    estimate,
                    word_pos: rng.get_word_pos(),
                },
            );
        }
        Ok(estimate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{NoisyEstimator, WorkArea};
    use rand::{Rng, SeedableRng};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// Counts how often it is asked; otherwise the noisy estimator.
    struct Counting {
        inner: NoisyEstimator,
        asked: AtomicUsize,
    }

    impl HoleEstimator for Counting {
        fn name(&self) -> &str {
            self.inner.name()
        }
        fn estimate(
            &self,
            placement: &Placement,
            rng: &mut ChaCha8Rng,
        ) -> Result<Option<HoleEstimate>, InsertError> {
            self.asked.fetch_add(1, Ordering::Relaxed);
            self.inner.estimate(placement, rng)
        }
    }

    fn stream(seed: u64, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        rng
    }

    #[test]
    fn a_repeat_is_the_same_answer_and_leaves_the_stream_where_asking_would() {
        let counting = Counting {
            inner: NoisyEstimator::new(1e-3, [0.0; 2]).unwrap(),
            asked: AtomicUsize::new(0),
        };
        let plain = NoisyEstimator::new(1e-3, [0.0; 2]).unwrap();
        let memo = Remembering::new(counting);
        let area = WorkArea::default();
        for round in 0..3 {
            for index in 0..20 {
                let (mut a, mut b) = (stream(7, index), stream(7, index));
                let (pa, pb) = (area.sample(&mut a), area.sample(&mut b));
                let got = memo.estimate(&pa, &mut a).unwrap();
                let want = plain.estimate(&pb, &mut b).unwrap();
                assert_eq!(got, want, "round {round}, trial {index}");
                // The next draw after the estimate is the same too.
                assert_eq!(a.next_u64(), b.next_u64());
            }
        }
        assert_eq!(memo.inner.asked.load(Ordering::Relaxed), 20);
        assert_eq!(memo.remembered(), 20);
    }

    #[test]
    fn another_stream_or_placement_is_another_question() {
        let memo = Remembering::new(NoisyEstimator::new(1e-3, [0.0; 2]).unwrap());
        let p = Placement {
            x_m: 0.5,
            y_m: 0.0,
            yaw_rad: 0.0,
        };
        let a = memo.estimate(&p, &mut stream(1, 0)).unwrap();
        let b = memo.estimate(&p, &mut stream(1, 1)).unwrap();
        let moved = Placement { x_m: 0.6, ..p };
        let c = memo.estimate(&moved, &mut stream(1, 0)).unwrap();
        assert_ne!(a, b);
        assert_ne!(a.unwrap().position_w_m[0], c.unwrap().position_w_m[0]);
        assert_eq!(memo.remembered(), 3);
    }
}

//! A fixed delay of whole control cycles, as on a real external-control link.

use nalgebra::Vector6;

/// Delays a stream of 6-vectors by a fixed number of cycles; allocation only at construction.
#[derive(Debug, Clone)]
pub struct DelayLine {
    buffer: Vec<Vector6<f64>>,
    head: usize,
}

impl DelayLine {
    /// A line of `cycles` cycles whose output is `initial` until the first input comes out.
    pub fn new(cycles: usize, initial: Vector6<f64>) -> Self {
        Self {
            buffer: vec![initial; cycles],
            head: 0,
        }
    }

    /// Pushes this cycle's value and returns the one pushed `cycles` cycles ago.
    pub fn push(&mut self, value: Vector6<f64>) -> Vector6<f64> {
        if self.buffer.is_empty() {
            return value;
        }
        let out = std::mem::replace(&mut self.buffer[self.head], value);
        self.head = (self.head + 1) % self.buffer.len();
        out
    }

    /// Sets every value in flight to `value`.
    pub fn fill(&mut self, value: Vector6<f64>) {
        self.buffer.iter_mut().for_each(|v| *v = value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_by_the_given_cycles() {
        for cycles in 0..4 {
            let mut d = DelayLine::new(cycles, Vector6::repeat(-1.0));
            for k in 0..10 {
                let out = d.push(Vector6::repeat(k as f64));
                let expected = if k >= cycles {
                    (k - cycles) as f64
                } else {
                    -1.0
                };
                assert_eq!(out, Vector6::repeat(expected));
            }
        }
    }
}

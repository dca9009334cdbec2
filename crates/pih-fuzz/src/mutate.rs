//! Havoc mutation: each input is a seed with a few random edits stacked on it (bit flips,
//! interesting integers, deleted, repeated and inserted ranges, ranges spliced in from another
//! seed, tokens from the target's dictionary, numbers in text swapped for extreme ones, a cut).
//!
//! Input `i` of a campaign depends only on the campaign's seed and `i` (its own ChaCha stream),
//! so any input can be rebuilt alone and a campaign can be split without changing its inputs.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Numbers that break parsers and arithmetic, written as text.
pub const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "0.0000000000000000000000001",
    "1e400",
    "65536",
    "2147483648",
    "1000000000000",
    "",
];

/// Edges of integer ranges, as bytes go.
const INTERESTING: &[u32] = &[
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x100,
    0x7fff,
    0x8000,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
];

/// Builds the inputs of a campaign from its seeds.
#[derive(Debug, Clone)]
pub struct Mutator {
    seeds: Vec<Vec<u8>>,
    dictionary: Vec<Vec<u8>>,
    max_len: usize,
    seed: u64,
}

impl Mutator {
    /// A mutator of `seeds` (at least one), with `dictionary` tokens (plus [`NUMBERS`]), making
    /// inputs of at most `max_len` bytes, from campaign seed `seed`.
    pub fn new(seeds: Vec<Vec<u8>>, dictionary: &[&[u8]], max_len: usize, seed: u64) -> Self {
        assert!(!seeds.is_empty(), "a mutator needs a seed input");
        let mut dictionary: Vec<Vec<u8>> = dictionary.iter().map(|t| t.to_vec()).collect();
        dictionary.extend(NUMBERS.iter().map(|n| n.as_bytes().to_vec()));
        Self {
            seeds,
            dictionary,
            max_len,
            seed,
        }
    }

    /// The seeds.
    pub fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }

    /// Input `i`: the seeds themselves first, then mutants.
    pub fn input(&self, i: u64) -> Vec<u8> {
        let n = self.seeds.len() as u64;
        if i < n {
            return self.seeds[i as usize].clone();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(i);
        let mut data = self.seeds[rng.random_range(0..self.seeds.len())].clone();
        let edits = 1 << rng.random_range(0..4u32);
        for _ in 0..edits {
            self.edit(&mut data, &mut rng);
        }
        data.truncate(self.max_len);
        data
    }

    fn edit(&self, data: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
        let len = data.len();
        let at = |rng: &mut ChaCha8Rng, len: usize| {
            if len == 0 {
                0
            } else {
                rng.random_range(0..len)
            }
        };
        match rng.random_range(0..11u32) {
            0 if len > 0 => {
                let i = at(rng, len);
                data[i] ^= 1 << rng.random_range(0..8u32);
            }
            1 if len > 0 => {
                let i = at(rng, len);
                data[i] = rng.random();
            }
            2 => {
                // An interesting integer, 1, 2 or 4 bytes wide, either byte order.
                let v = INTERESTING[rng.random_range(0..INTERESTING.len())];
                let width = 1 << rng.random_range(0..3u32);
                let bytes = if rng.random() {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                };
                let bytes = if width == 4 {
                    &bytes[..]
                } else {
                    &bytes[4 - width..]
                };
                if len >= width {
                    let i = rng.random_range(0..=len - width);
                    data[i..i + width].copy_from_slice(bytes);
                }
            }
            3 if len > 0 => {
                let i = at(rng, len);
                let n = rng.random_range(1..=(len - i).min(64));
                data.drain(i..i + n);
            }
            4 if len > 0 => {
                // Repeat a range, up to a few hundred times (the one edit that makes inputs grow).
                let i = at(rng, len);
                let n = rng.random_range(1..=(len - i).min(256));
                let times = 1 << rng.random_range(0..9u32);
                let chunk: Vec<u8> = data[i..i + n].to_vec();
                let j = at(rng, len + 1);
                let rep: Vec<u8> = chunk.iter().copied().cycle().take(n * times).collect();
                data.splice(j..j, rep);
            }
            5 => {
                let j = at(rng, len + 1);
                let n = rng.random_range(1..=16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                data.splice(j..j, bytes);
            }
            6 => {
                // A range of another seed over a range of this input.
                let other = &self.seeds[rng.random_range(0..self.seeds.len())];
                if !other.is_empty() {
                    let i = rng.random_range(0..other.len());
                    let n = rng.random_range(1..=(other.len() - i).min(512));
                    let j = at(rng, len + 1);
                    let cut = rng.random_range(0..=(len - j).min(512));
                    data.splice(j..j + cut, other[i..i + n].iter().copied());
                }
            }
            7 | 8 => {
                let token = &self.dictionary[rng.random_range(0..self.dictionary.len())];
                let j = at(rng, len + 1);
                if rng.random() {
                    data.splice(j..j, token.iter().copied());
                } else {
                    let cut = token.len().min(len - j);
                    data.splice(j..j + cut, token.iter().copied());
                }
            }
            9 => swap_number(data, rng),
            _ if len > 0 => {
                let keep = rng.random_range(0..len);
                data.truncate(keep);
            }
            _ => {}
        }
    }
}

/// Replaces one run of number characters in the text with one of [`NUMBERS`].
fn swap_number(data: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let is_num = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E');
    let starts: Vec<usize> = (0..data.len())
        .filter(|&i| data[i].is_ascii_digit() && (i == 0 || !is_num(data[i - 1])))
        .collect();
    if starts.is_empty() {
        return;
    }
    let s = starts[rng.random_range(0..starts.len())];
    let e = (s..data.len())
        .find(|&i| !is_num(data[i]))
        .unwrap_or(data.len());
    let n = NUMBERS[rng.random_range(0..NUMBERS.len())];
    data.splice(s..e, n.bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_depend_only_on_seed_and_index() {
        let m = Mutator::new(
            vec![b"speed = 0.001\n".to_vec(), b"[a]\nb = 2".to_vec()],
            &[b"="],
            64,
            9,
        );
        assert_eq!(m.input(0), b"speed = 0.001\n");
        for i in 2..200 {
            assert_eq!(m.input(i), m.input(i));
            assert!(m.input(i).len() <= 64);
        }
        let distinct: std::collections::HashSet<Vec<u8>> = (2..200).map(|i| m.input(i)).collect();
        assert!(distinct.len() > 150, "{} distinct inputs", distinct.len());
        let other = Mutator::new(m.seeds().to_vec(), &[b"="], 64, 10);
        assert!((2..50).any(|i| other.input(i) != m.input(i)));
    }

    #[test]
    fn numbers_in_text_are_swapped_whole() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let mut d = b"x = 12.5e-3;".to_vec();
            swap_number(&mut d, &mut rng);
            let s = String::from_utf8(d).unwrap();
            let mid = &s[4..s.len() - 1];
            assert!(NUMBERS.contains(&mid), "{s}");
        }
    }
}

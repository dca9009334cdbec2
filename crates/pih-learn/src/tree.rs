//! One CART classification tree for boolean labels: binary splits x_f <= t chosen by the largest
//! decrease of weighted Gini impurity among a random subset of the features at each node, grown
//! until the leaves are pure (or a size limit), as scikit-learn's `DecisionTreeClassifier` with
//! `max_features` < d. Sample weights are the bootstrap counts of the forest, which for Gini is the
//! same as repeating the rows but cheaper.
//!
//! While growing, every split adds w_node g_node - w_left g_left - w_right g_right (w the weight,
//! g the Gini impurity) to its feature's impurity decrease; the forest normalises these into
//! importances.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::matrix::Matrix;

/// A node of a [`Tree`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Node {
    /// Terminal node.
    Leaf {
        /// Weighted fraction of training samples with label true that reached this leaf.
        p_true: f64,
    },
    /// Internal node: rows with `x[feature] <= threshold` go to `left`, others to `right`.
    Split {
        /// Feature index.
        feature: usize,
        /// Threshold, in the feature's units (the midpoint between two training values).
        threshold: f64,
        /// Index of the left child in [`Tree::nodes`].
        left: usize,
        /// Index of the right child.
        right: usize,
    },
}

/// A fitted classification tree; node 0 is the root.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    /// The nodes, parents before their children.
    pub nodes: Vec<Node>,
}

impl Tree {
    /// P(label = true) for one row (the leaf's training fraction).
    pub fn predict_row(&self, row: &[f64]) -> f64 {
        let mut k = 0;
        loop {
            match self.nodes[k] {
                Node::Leaf { p_true } => return p_true,
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    k = if row[feature] <= threshold {
                        left
                    } else {
                        right
                    }
                }
            }
        }
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }
}

/// Growth limits of a tree (validated by the forest's params).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Growth {
    pub(crate) max_features: usize,
    pub(crate) max_depth: Option<usize>,
    pub(crate) min_samples_split: usize,
    pub(crate) min_samples_leaf: usize,
}

/// Two values closer than this are not separated by a threshold (scikit-learn's 1e-7 too), so
/// that the midpoint is a number strictly between them.
const FEATURE_THRESHOLD: f64 = 1e-7;

/// One candidate split.
#[derive(Clone, Copy)]
struct Best {
    feature: usize,
    threshold: f64,
    /// Σ_children (Σ_c w_c²) / w_child: the larger, the smaller the weighted child impurity.
    proxy: f64,
}

/// Weighted class totals.
#[derive(Clone, Copy, Default)]
struct Counts {
    w0: f64,
    w1: f64,
}

impl Counts {
    fn total(self) -> f64 {
        self.w0 + self.w1
    }
    fn gini(self) -> f64 {
        let t = self.total();
        if t <= 0.0 {
            return 0.0;
        }
        let (p0, p1) = (self.w0 / t, self.w1 / t);
        1.0 - p0 * p0 - p1 * p1
    }
    fn add(&mut self, label: bool, w: f64) {
        if label { self.w1 += w } else { self.w0 += w }
    }
}

/// Grows a tree on the rows with non-zero `weights`; adds each feature's total weighted impurity
/// decrease to `decrease` and returns the tree and the root's weight.
pub(crate) fn grow(
    x: &Matrix,
    labels: &[bool],
    weights: &[f64],
    growth: Growth,
    rng: &mut ChaCha8Rng,
    decrease: &mut [f64],
) -> (Tree, f64) {
    let d = x.n_cols();
    let mut idx: Vec<usize> = (0..x.n_rows()).filter(|&i| weights[i] > 0.0).collect();
    let mut nodes = Vec::new();
    // (start, end, depth, slot to patch in the parent, is left child)
    let mut stack = vec![(0usize, idx.len(), 0usize, usize::MAX, false)];
    let mut features: Vec<usize> = (0..d).collect();
    let mut sorted: Vec<(f64, usize)> = Vec::with_capacity(idx.len());
    let mut root_weight = 0.0;
    while let Some((start, end, depth, parent, is_left)) = stack.pop() {
        let me = nodes.len();
        if parent != usize::MAX
            && let Node::Split { left, right, .. } = &mut nodes[parent]
        {
            if is_left { *left = me } else { *right = me }
        }
        let mut counts = Counts::default();
        for &i in &idx[start..end] {
            counts.add(labels[i], weights[i]);
        }
        if me == 0 {
            root_weight = counts.total();
        }
        let n_node = end - start;
        let impurity = counts.gini();
        let is_leaf = growth.max_depth.is_some_and(|m| depth >= m)
            || n_node < growth.min_samples_split
            || n_node < 2 * growth.min_samples_leaf
            || impurity <= f64::EPSILON;
        let best = if is_leaf {
            None
        } else {
            best_split(
                x,
                labels,
                weights,
                &idx[start..end],
                counts,
                growth,
                rng,
                &mut features,
                &mut sorted,
            )
        };
        let Some(best) = best else {
            nodes.push(Node::Leaf {
                p_true: counts.w1 / counts.total(),
            });
            continue;
        };
        // Partition idx[start..end] so that the left child's rows come first.
        let mut mid = start;
        for k in start..end {
            if x.get(idx[k], best.feature) <= best.threshold {
                idx.swap(k, mid);
                mid += 1;
            }
        }
        let (mut cl, mut cr) = (Counts::default(), Counts::default());
        for &i in &idx[start..mid] {
            cl.add(labels[i], weights[i]);
        }
        for &i in &idx[mid..end] {
            cr.add(labels[i], weights[i]);
        }
        decrease[best.feature] +=
            counts.total() * impurity - cl.total() * cl.gini() - cr.total() * cr.gini();
        nodes.push(Node::Split {
            feature: best.feature,
            threshold: best.threshold,
            left: 0,
            right: 0,
        });
        // Right pushed first so the left subtree is grown (and numbered) first.
        stack.push((mid, end, depth + 1, me, false));
        stack.push((start, mid, depth + 1, me, true));
    }
    (Tree { nodes }, root_weight)
}

/// The best split of the node's rows among features drawn at random without replacement, until
/// `max_features` non-constant ones have been examined (constant ones do not count, as in
/// scikit-learn, so a node with any non-constant feature always gets a split).
#[allow(clippy::too_many_arguments)]
fn best_split(
    x: &Matrix,
    labels: &[bool],
    weights: &[f64],
    rows: &[usize],
    total: Counts,
    growth: Growth,
    rng: &mut ChaCha8Rng,
    features: &mut [usize],
    sorted: &mut Vec<(f64, usize)>,
) -> Option<Best> {
    let d = features.len();
    let mut best: Option<Best> = None;
    let mut visited = 0;
    for k in 0..d {
        if visited >= growth.max_features {
            break;
        }
        let j = rng.random_range(k..d);
        features.swap(k, j);
        let f = features[k];
        sorted.clear();
        sorted.extend(rows.iter().map(|&i| (x.get(i, f), i)));
        sorted.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if sorted[sorted.len() - 1].0 <= sorted[0].0 + FEATURE_THRESHOLD {
            continue;
        }
        visited += 1;
        let mut left = Counts::default();
        let n = sorted.len();
        for p in 0..n - 1 {
            let (v, i) = sorted[p];
            left.add(labels[i], weights[i]);
            let next = sorted[p + 1].0;
            if next <= v + FEATURE_THRESHOLD {
                continue;
            }
            let (nl, nr) = (p + 1, n - p - 1);
            if nl < growth.min_samples_leaf || nr < growth.min_samples_leaf {
                continue;
            }
            let right = Counts {
                w0: total.w0 - left.w0,
                w1: total.w1 - left.w1,
            };
            let proxy = (left.w0 * left.w0 + left.w1 * left.w1) / left.total()
                + (right.w0 * right.w0 + right.w1 * right.w1) / right.total();
            if best.is_none_or(|b| proxy > b.proxy) {
                let mut threshold = 0.5 * (v + next);
                // Rounding can land the midpoint on the upper value; keep it strictly below.
                if threshold >= next {
                    threshold = v;
                }
                best = Some(Best {
                    feature: f,
                    threshold,
                    proxy,
                });
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn growth(max_features: usize) -> Growth {
        Growth {
            max_features,
            max_depth: None,
            min_samples_split: 2,
            min_samples_leaf: 1,
        }
    }

    #[test]
    fn one_split_separates_a_threshold_rule_and_books_its_decrease() {
        // Label = x0 > 2.5; x1 is noise.
        let x = Matrix::from_rows(&[[1.0, 5.0], [2.0, 1.0], [3.0, 4.0], [4.0, 2.0]]).unwrap();
        let y = [false, false, true, true];
        let mut dec = vec![0.0; 2];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (tree, root) = grow(&x, &y, &[1.0; 4], growth(2), &mut rng, &mut dec);
        assert_eq!(root, 4.0);
        assert_eq!(tree.node_count(), 3);
        match tree.nodes[0] {
            Node::Split {
                feature, threshold, ..
            } => assert_eq!((feature, threshold), (0, 2.5)),
            _ => panic!("root is a leaf"),
        }
        // Root Gini 0.5 with weight 4, pure children: decrease 2.
        assert_eq!(dec, vec![2.0, 0.0]);
        assert_eq!(tree.predict_row(&[0.0, 0.0]), 0.0);
        assert_eq!(tree.predict_row(&[9.0, 0.0]), 1.0);
    }

    #[test]
    fn weights_act_as_repeated_rows_and_zero_weight_rows_are_ignored() {
        let x = Matrix::from_rows(&[[1.0], [2.0], [3.0], [10.0]]).unwrap();
        let y = [false, true, true, false];
        let mut dec = vec![0.0; 1];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // Row 3 out of the bootstrap; row 0 counted twice.
        let (tree, root) = grow(&x, &y, &[2.0, 1.0, 1.0, 0.0], growth(1), &mut rng, &mut dec);
        assert_eq!(root, 4.0);
        assert_eq!(tree.node_count(), 3);
        assert_eq!(tree.predict_row(&[10.0]), 1.0);
        // Gini of (2 false, 2 true) is 0.5, weight 4.
        assert!((dec[0] - 2.0).abs() < 1e-15);
    }

    #[test]
    fn constant_features_do_not_use_up_the_feature_budget() {
        // Only feature 2 varies; with max_features 1 the tree must still find it.
        let x = Matrix::from_rows(&[
            [1.0, 7.0, 0.0],
            [1.0, 7.0, 1.0],
            [1.0, 7.0, 2.0],
            [1.0, 7.0, 3.0],
        ])
        .unwrap();
        let y = [true, true, false, false];
        for seed in 0..5 {
            let mut dec = vec![0.0; 3];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (tree, _) = grow(&x, &y, &[1.0; 4], growth(1), &mut rng, &mut dec);
            assert_eq!(tree.node_count(), 3, "seed {seed}");
            assert!(dec[0] == 0.0 && dec[1] == 0.0 && dec[2] > 0.0);
        }
    }

    #[test]
    fn identical_rows_with_different_labels_make_a_mixed_leaf() {
        let x = Matrix::from_rows(&[[1.0], [1.0], [1.0]]).unwrap();
        let y = [true, false, true];
        let mut dec = vec![0.0];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let (tree, _) = grow(&x, &y, &[1.0; 3], growth(1), &mut rng, &mut dec);
        assert_eq!(tree.nodes, vec![Node::Leaf { p_true: 2.0 / 3.0 }]);
    }
}

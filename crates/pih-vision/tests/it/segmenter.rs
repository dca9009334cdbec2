//! The learned segmenter: it learns (loss goes down), training is reproducible, model files
//! round-trip and a wrong version is a clear error.

use pih_vision::dataset::{GenerateParams, generate};
use pih_vision::perception::features::{TrainSample, training_sample};
use pih_vision::perception::segmenter::{Arch, Segmenter, TrainParams, train};

fn samples(n: u64) -> Vec<TrainSample> {
    let params = GenerateParams {
        seed: 77,
        ..Default::default()
    };
    (0..n)
        .map(|i| {
            let g = generate(&params, i).unwrap();
            training_sample(&g.frame, &g.annotation).unwrap()
        })
        .collect()
}

fn quick(steps: usize) -> TrainParams {
    TrainParams {
        seed: 3,
        epochs: 1000,
        batch_size: 4,
        crop: 32,
        max_steps: steps,
        arch: Arch {
            c1: 4,
            c2: 8,
            c3: 8,
        },
        ..Default::default()
    }
}

#[test]
fn a_few_steps_of_training_reduce_the_loss_and_repeat_exactly() {
    let data = samples(4);
    let start = train(&data, &quick(1), &mut |_| {}).unwrap();
    let mut calls = 0;
    let trained = train(&data, &quick(40), &mut |p| {
        calls += 1;
        assert!(p.loss.is_finite() && p.step <= p.steps);
    })
    .unwrap();
    assert_eq!(calls, 40);
    let (l0, l1) = (
        start.loss(&data, 8.0).unwrap(),
        trained.loss(&data, 8.0).unwrap(),
    );
    assert!(l1 < 0.7 * l0, "loss {l0} -> {l1}");
    let again = train(&data, &quick(40), &mut |_| {}).unwrap();
    assert_eq!(trained.to_bytes().unwrap(), again.to_bytes().unwrap());

    // Round trip through bytes gives the same probabilities.
    let back = Segmenter::from_bytes(&trained.to_bytes().unwrap()).unwrap();
    assert_eq!(
        back.probabilities(&data[0].input).unwrap(),
        trained.probabilities(&data[0].input).unwrap()
    );
}

#[test]
fn a_model_of_another_version_or_a_corrupt_one_is_refused() {
    let data = samples(1);
    let seg = train(&data, &quick(1), &mut |_| {}).unwrap();
    let mut bytes = seg.to_bytes().unwrap();
    let key = b"\"schema_version\":1";
    let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len() - 1;
    bytes[at] = b'7';
    let e = Segmenter::from_bytes(&bytes).unwrap_err().to_string();
    assert!(e.contains("schema_version 7"), "{e}");
    let good = seg.to_bytes().unwrap();
    assert!(Segmenter::from_bytes(&good[..good.len() - 3]).is_err());
    assert!(Segmenter::from_bytes(b"not a model").is_err());
}

#[test]
fn the_model_does_not_depend_on_the_number_of_threads() {
    let data = samples(4);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| train(&data, &quick(6), &mut |_| {}).unwrap())
            .to_bytes()
            .unwrap()
    };
    assert_eq!(on(1), on(3));
}

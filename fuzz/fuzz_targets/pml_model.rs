//! libFuzzer target: any bytes become a PML model (1..6 axes, raw f64 vertices,
//! values and periods, any policy) and query points (raw f64 bits). Invariants:
//! no panic; a query's only error is `OutOfBounds`; the cell is SPEC §1.2's
//! `max{j : d[j] <= x}`; finite in-range points give finite values; a batch equals
//! its points one by one.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pml_core::{Axis, Boundary, PmlError, PmlModel};

#[path = "../../crates/pml-core/tests/common/mod.rs"]
mod common;

use common::match_seams;

/// Reads the input front to back; past its end, zeros.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> u8 {
        let (b, rest) = self.0.split_first().map_or((0, &[][..]), |(b, r)| (*b, r));
        self.0 = rest;
        b
    }

    fn float(&mut self) -> f64 {
        f64::from_bits(u64::from_le_bytes(std::array::from_fn(|_| self.byte())))
    }

    /// Mostly a small ordinary number (1 byte), sometimes raw bits (8 bytes).
    fn number(&mut self) -> f64 {
        match self.byte() {
            b @ 0..=199 => f64::from(b) / 16.0 - 6.0,
            _ => self.float(),
        }
    }
}

fn policy(tag: u8, vertices: &[f64], period: f64) -> Boundary {
    let span = vertices[vertices.len() - 1] - vertices[0];
    match tag % 5 {
        0 => Boundary::Extrapolate,
        1 => Boundary::Clamp,
        2 => Boundary::Error,
        3 => Boundary::Periodic { period: span },
        _ => Boundary::Periodic { period },
    }
}

fuzz_target!(|data: &[u8]| {
    let mut input = Bytes(data);
    let n = 1 + usize::from(input.byte()) % 6;
    let m = 1 + usize::from(input.byte()) % 3;
    let mut axes = Vec::new();
    for k in 0..n {
        let count = 2 + usize::from(input.byte()) % 4;
        let mut v = vec![input.number()];
        for _ in 1..count {
            let last = v[v.len() - 1];
            v.push(last + input.number().abs());
        }
        let (tag, period) = (input.byte(), input.number());
        match Axis::numbered(k, v.clone(), policy(tag, &v, period)) {
            Ok(axis) => axes.push(axis),
            Err(_) => return, // typed; its exact variant is checked by tests/fuzz_pml.rs
        }
    }
    let size = axes.iter().map(Axis::len).product::<usize>() * m;
    let mut values: Vec<f64> = (0..size).map(|_| input.number()).collect();
    if input.byte() % 8 != 0 {
        match_seams(&axes, &mut values, m); // mostly: so that periodic models get built
    }
    let Ok(model) = PmlModel::new(axes, values, m) else { return };
    let points: Vec<f64> = (0..n * (1 + usize::from(input.byte()) % 16))
        .map(|_| input.number())
        .collect();
    let mut singles = Vec::new();
    for x in points.chunks_exact(n) {
        let mut value = vec![0.0; m];
        let (mut index, mut t) = (vec![0; n], vec![0.0; n]);
        match (model.value_into(x, &mut value), model.cell(x, &mut index, &mut t)) {
            (Ok(()), Ok(())) => {}
            (Err(PmlError::OutOfBounds { .. }), Err(PmlError::OutOfBounds { .. })) => return,
            other => panic!("unexpected {other:?}"),
        }
        let mut in_range = true;
        for (k, axis) in model.axes().iter().enumerate() {
            let d = axis.vertices();
            let (lo, hi) = (d[0], d[d.len() - 1]);
            let x = match axis.boundary() {
                Boundary::Clamp => x[k].clamp(lo, hi),
                _ => x[k],
            };
            if !x.is_nan() && !matches!(axis.boundary(), Boundary::Periodic { .. }) {
                let sigma = d[..d.len() - 1].partition_point(|&v| v <= x).saturating_sub(1);
                assert_eq!(index[k], sigma, "cell of {x} on axis {k}");
            }
            in_range &= x.is_finite() && (lo..=hi).contains(&x);
        }
        let bounded = model.values().iter().all(|v| v.abs() <= 1e307);
        if in_range && bounded {
            assert!(value.iter().all(|v| v.is_finite()), "{x:?} gave {value:?}");
        }
        singles.extend(value);
    }
    let mut batch = vec![0.0; singles.len()];
    model.values_into(&points[..points.len() / n * n], &mut batch, false).unwrap();
    let same = batch.iter().zip(&singles).all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
    assert!(same, "batch {batch:?} vs points {singles:?}");
});

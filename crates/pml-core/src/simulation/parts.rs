//! What a closed-loop run needs of the plant and the controller ([`LoopParts`]),
//! and the parts of a built-in plant ([`Static`]), monomorphised over its sizes.

use nalgebra::SVector;

use crate::lie::LieModel;
use crate::{Plant, Singularity, TrackingController};

/// What a closed-loop run needs of the plant and the controller, on slices of
/// the described lengths (checked before the run starts).
pub(crate) trait LoopParts: Send {
    /// Number of plant states n.
    fn n_states(&self) -> usize;

    /// The relative degree of every output (the number of inputs is its length).
    fn relative_degrees(&self) -> &[usize];

    /// μ at `state` for the stacked reference derivatives `eta_ref` (SPEC §5), into `mu`.
    fn control(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity>;

    /// The simulated plant's `Ẋ = f(X, μ)` into `dstate`.
    fn rhs(&mut self, state: &[f64], mu: &[f64], dstate: &mut [f64]);

    /// [`control`](Self::control) at the true `state`, then [`rhs`](Self::rhs) under that μ;
    /// parts may share work between the two.
    #[inline]
    fn control_and_rhs(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        dstate: &mut [f64],
    ) -> Result<(), Singularity> {
        control_then_rhs(self, state, eta_ref, mu, dstate)
    }

    /// [`control`](Self::control) at the true `state`, then the record's
    /// [`physical_inputs`](Self::physical_inputs) under that μ and [`output`](Self::output);
    /// parts may share work between them.
    #[inline]
    fn control_and_record(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        inputs: &mut [f64],
        eta: &mut [f64],
    ) -> Result<(), Singularity> {
        control_then_record(self, state, eta_ref, mu, inputs, eta)
    }

    /// The simulated plant's output `η(X)` into `eta`.
    fn output(&mut self, state: &[f64], eta: &mut [f64]);

    /// The simulated plant's physical inputs into `out`.
    fn physical_inputs(&mut self, state: &[f64], mu: &[f64], out: &mut [f64]);

    /// [`Plant::input_affine`] into `c`, `d` (one entry per physical input); false when the
    /// plant does not give it (the default).
    fn input_affine(
        &mut self,
        _state: &[f64],
        _mu: &[f64],
        _c: &mut [f64],
        _d: &mut [f64],
    ) -> bool {
        false
    }
}

/// [`LoopParts::control_and_rhs`] with nothing shared: the control, then the plant under it.
#[inline]
pub(crate) fn control_then_rhs<L: LoopParts + ?Sized>(
    parts: &mut L,
    state: &[f64],
    eta_ref: &[f64],
    mu: &mut [f64],
    dstate: &mut [f64],
) -> Result<(), Singularity> {
    parts.control(state, eta_ref, mu)?;
    parts.rhs(state, mu, dstate);
    Ok(())
}

/// [`LoopParts::control_and_record`] with nothing shared: the control, then the record's values.
#[inline]
pub(crate) fn control_then_record<L: LoopParts + ?Sized>(
    parts: &mut L,
    state: &[f64],
    eta_ref: &[f64],
    mu: &mut [f64],
    inputs: &mut [f64],
    eta: &mut [f64],
) -> Result<(), Singularity> {
    parts.control(state, eta_ref, mu)?;
    parts.physical_inputs(state, mu, inputs);
    parts.output(state, eta);
    Ok(())
}

/// A built-in plant `Pl` under a tracking law over model `M`, sizes known at compile time.
pub(crate) struct Static<'a, const N: usize, const P: usize, Pl, M> {
    pub(crate) plant: &'a Pl,
    pub(crate) controller: &'a TrackingController<N, P, M>,
    /// The controller's model is the exact one of a plant equal to `plant`: its
    /// primitives at the true state are the plant's own functions there, which
    /// [`LoopParts::control_and_rhs`] then evaluates once for both.
    pub(crate) shared: bool,
}

/// `values` as a fixed-size array reference (lengths are checked before a run
/// starts, so this always succeeds; fixed sizes let the copies inline).
#[inline(always)]
fn fixed<const K: usize>(values: &[f64]) -> SVector<f64, K> {
    match <&[f64; K]>::try_from(values) {
        Ok(array) => SVector::from(*array),
        Err(_) => SVector::from_column_slice(values),
    }
}

/// Writes `value` into `out` (of length K, as [`fixed`]).
#[inline(always)]
fn store<const K: usize>(value: SVector<f64, K>, out: &mut [f64]) {
    match <&mut [f64; K]>::try_from(&mut *out) {
        Ok(array) => *array = value.into(),
        Err(_) => out.copy_from_slice(value.as_slice()),
    }
}

impl<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>> LoopParts
    for Static<'_, N, P, Pl, M>
{
    fn n_states(&self) -> usize {
        N
    }

    fn relative_degrees(&self) -> &[usize] {
        &M::Plant::RELATIVE_DEGREES
    }

    #[inline]
    fn control(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity> {
        store(self.controller.control(&fixed(state), eta_ref)?, mu);
        Ok(())
    }

    #[inline]
    fn rhs(&mut self, state: &[f64], mu: &[f64], dstate: &mut [f64]) {
        store(self.plant.rhs(&fixed(state), &fixed(mu)), dstate);
    }

    #[inline]
    fn control_and_rhs(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        dstate: &mut [f64],
    ) -> Result<(), Singularity> {
        if !self.shared {
            return control_then_rhs(self, state, eta_ref, mu, dstate);
        }
        let x = fixed(state);
        let model = self.controller.model();
        let channels = model.primitives(&x);
        let control = self
            .controller
            .law(&model.lie_terms_from(&x, &channels), eta_ref)?;
        store(control, mu);
        store(model.plant_rhs(&x, &control, &channels), dstate);
        Ok(())
    }

    fn output(&mut self, state: &[f64], eta: &mut [f64]) {
        store(self.plant.output(&fixed(state)), eta);
    }

    fn physical_inputs(&mut self, state: &[f64], mu: &[f64], out: &mut [f64]) {
        store(self.plant.physical_inputs(&fixed(state), &fixed(mu)), out);
    }

    fn input_affine(&mut self, state: &[f64], mu: &[f64], c: &mut [f64], d: &mut [f64]) -> bool {
        let Some((c_value, d_value)) = self.plant.input_affine(&fixed(state), &fixed(mu)) else {
            return false;
        };
        store(c_value, c);
        store(d_value, d);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlModel, ControllerVariant, Gains, Quadrotor, TableSource, Tricycle};

    /// Both halves of [`LoopParts::control_and_rhs`] with and without sharing the
    /// exact primitives, bit for bit, at states from `states`.
    fn sharing_changes_nothing<const N: usize, const P: usize, Pl>(plant: Pl, states: &[[f64; N]])
    where
        Pl: Plant<N, P> + crate::PrimitiveTable,
        ControlModel<Pl, TableSource<Pl>>: LieModel<N, P, Plant = Pl>,
    {
        let model = ControlModel {
            plant,
            primitives: TableSource::new(ControllerVariant::Exact, plant, &[]).unwrap(),
        };
        let gains = Gains::lqr(&Pl::RELATIVE_DEGREES).unwrap();
        let controller = TrackingController::new(model, &gains).unwrap();
        let reference: Vec<f64> = (0..N + P).map(|i| 0.1 * i as f64 - 0.3).collect();
        for state in states {
            let mut results = Vec::new();
            for shared in [false, true] {
                let mut parts = Static {
                    plant: &plant,
                    controller: &controller,
                    shared,
                };
                let (mut mu, mut dstate) = (vec![f64::NAN; P], vec![f64::NAN; N]);
                parts
                    .control_and_rhs(state, &reference, &mut mu, &mut dstate)
                    .unwrap();
                results.push((mu, dstate));
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for k in 0..2 {
                let (a, b) = [
                    (&results[0].0, &results[1].0),
                    (&results[0].1, &results[1].1),
                ][k];
                assert_eq!(bits(a), bits(b), "at {state:?}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn sharing_the_exact_primitives_changes_nothing() {
        sharing_changes_nothing(
            Tricycle::default(),
            &[
                [5.0, 0.0, 1.5, 0.0, 2.5, 0.0],
                [-1.0, 2.0, -7.0, 1.3, 0.7, -0.4],
            ],
        );
        let mut tilted = [0.0; 14];
        tilted[3..6].copy_from_slice(&[0.4, -0.3, 0.2]);
        tilted[9..14].copy_from_slice(&[0.1, -0.2, 0.3, 7.0, 0.5]);
        let hover = Quadrotor::default().hover_state();
        sharing_changes_nothing(
            Quadrotor::default(),
            &[<[f64; 14]>::try_from(hover.as_slice()).unwrap(), tilted],
        );
    }

    /// The shared path is taken only for an exact controller of an equal plant: a
    /// controller that believes other parameters gives the same run as under
    /// noise of σ = 0, which never shares (the controller sees `x + 0`).
    #[test]
    fn a_mismatched_controller_does_not_share() {
        let scenario = crate::Scenario::named("tricycle-ellipse").unwrap();
        for believed in [Tricycle::default(), Tricycle::new(1.2, 1.0).unwrap()] {
            let controller =
                crate::AnyController::new(&believed.into(), ControllerVariant::Exact, None, None)
                    .unwrap();
            let run = |options: crate::SimOptions| {
                crate::simulate(
                    &scenario.plant,
                    &controller,
                    scenario.reference.as_ref(),
                    &scenario.initial_state,
                    options,
                )
                .unwrap()
                .state
            };
            let options = crate::SimOptions::new(0.01, 5.0).unwrap();
            let plain = run(options.clone());
            let measured = run(options.with_noise(vec![0.0; 6], 1));
            assert_eq!(plain, measured, "believed {believed:?}");
        }
    }
}

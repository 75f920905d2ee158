//! The tracking law of SPEC §5 over a program's Lie tape, and its closed loop.
//!
//! Per evaluation: the channels (analytic, or the atoms' PML lookups through
//! the same [`TableSource`] the built-ins use), then the Lie tape gives
//! `η^(k)`, `b` and `A`, then `μ = A⁻¹(v − b)` by the shared elimination.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use super::table::ProgramTable;
use super::tape::Tape;
use super::{Compiled, ProgramPlant, Shared};
use crate::control_error::with_parameters_named;
use crate::controller::solve_inline;
use crate::simulation::{control_then_record, control_then_rhs, LoopParts, Run};
use crate::{
    AnyPlant, ControlError, ControllerVariant, DynController, DynRun, Gains, Grids, OutputLieTerms,
    PrimitiveSource, Reference, SimOptions, Singularity, TableSource,
};

/// A program plant's controller of one variant.
#[derive(Debug)]
pub(crate) struct ProgramController {
    compiled: Arc<Compiled>,
    variant: ControllerVariant,
    grids: Option<Grids>,
    /// The atoms' PML models (`None` for the exact variant).
    source: Option<TableSource<ProgramTable>>,
    /// `F_{i,k}` stacked like the Lie tape's `η^(k)`.
    gains: Vec<f64>,
}

impl ProgramController {
    /// The controller of `variant` on `grids` (sampled now) with `gains` (checked).
    pub(crate) fn new(
        compiled: Arc<Compiled>,
        variant: ControllerVariant,
        grids: &Grids,
        gains: &Gains,
    ) -> Result<Self, ControlError> {
        let degrees = &compiled.description.relative_degrees;
        let gains = Gains::new(gains.per_output().to_vec(), degrees)?;
        let source = match variant {
            ControllerVariant::Exact => None,
            _ => Some(
                TableSource::new(variant, ProgramTable(compiled.clone()), &grids.vertices())
                    .map_err(|e| {
                        with_parameters_named(
                            e,
                            &compiled.description.parameter_names,
                            &compiled.parameters,
                        )
                    })?,
            ),
        };
        Ok(Self {
            variant,
            grids: grids.kept_for(variant)?,
            source,
            gains: gains.per_output().iter().flatten().copied().collect(),
            compiled,
        })
    }

    /// Buffers for one evaluation at a time.
    fn scratch(&self) -> Scratch {
        let c = &self.compiled;
        let (n, p) = (c.description.n_states(), c.description.n_inputs());
        Scratch {
            registers: vec![0.0; c.registers()],
            channels: vec![0.0; c.atoms.channels()],
            point: vec![0.0; c.description.coordinates.len()],
            lie: vec![0.0; n + p + p * p],
            v: vec![0.0; p],
            carried: Vec::new(),
        }
    }

    /// The Lie tape's results at `state` into `scratch.lie`.
    fn lie_into(&self, state: &[f64], scratch: &mut Scratch) {
        let c = &self.compiled;
        match &self.source {
            None => c.channels.eval(
                [state, &[], &c.parameters, &[]],
                &mut scratch.registers,
                &mut scratch.channels,
            ),
            Some(source) => {
                for (z, coordinate) in scratch.point.iter_mut().zip(&c.description.coordinates) {
                    *z = state[coordinate.state];
                }
                source.at(&scratch.point, &mut scratch.channels);
            }
        }
        c.lie.eval(
            [state, &[], &c.parameters, &scratch.channels],
            &mut scratch.registers,
            &mut scratch.lie,
        );
    }

    /// μ at `state` for the stacked reference derivatives `reference` (SPEC §5).
    fn control_into(
        &self,
        state: &[f64],
        reference: &[f64],
        mu: &mut [f64],
        scratch: &mut Scratch,
    ) -> Result<(), Singularity> {
        self.lie_into(state, scratch);
        self.law(&scratch.lie, &mut scratch.v, reference, mu)
    }

    /// μ from the Lie tape's results `lie`, with `v` for the new inputs' targets (SPEC §5).
    fn law(
        &self,
        lie: &[f64],
        v: &mut [f64],
        reference: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity> {
        let degrees = &self.compiled.description.relative_degrees;
        let (n, p) = (self.compiled.description.n_states(), degrees.len());
        let (mut own, mut theirs) = (0, 0);
        for (i, &r) in degrees.iter().enumerate() {
            let feedback: f64 = (0..r)
                .map(|k| self.gains[own + k] * (lie[own + k] - reference[theirs + k]))
                .sum();
            v[i] = reference[theirs + r] - feedback;
            own += r;
            theirs += r + 1;
        }
        let (b, a) = lie[n..].split_at(p);
        solve_rows(a, b, v, mu)
    }
}

/// `μ = A⁻¹(v − b)` with `A` row-major, fixed-size for p ≤ 4 (the common case, no allocation).
fn solve_rows(a: &[f64], b: &[f64], v: &[f64], mu: &mut [f64]) -> Result<(), Singularity> {
    fn fixed<const P: usize>(
        a: &[f64],
        b: &[f64],
        v: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity> {
        let solved = solve_inline(
            &SMatrix::<f64, P, P>::from_row_slice(a),
            &SVector::<f64, P>::from_column_slice(b),
            &SVector::<f64, P>::from_column_slice(v),
        )?;
        mu.copy_from_slice(solved.as_slice());
        Ok(())
    }
    match b.len() {
        1 => fixed::<1>(a, b, v, mu),
        2 => fixed::<2>(a, b, v, mu),
        3 => fixed::<3>(a, b, v, mu),
        4 => fixed::<4>(a, b, v, mu),
        p => {
            let solved = solve_inline(
                &DMatrix::from_row_slice(p, p, a),
                &DVector::from_column_slice(b),
                &DVector::from_column_slice(v),
            )?;
            mu.copy_from_slice(solved.as_slice());
            Ok(())
        }
    }
}

/// Per-evaluation buffers.
#[derive(Debug, Clone)]
struct Scratch {
    registers: Vec<f64>,
    channels: Vec<f64>,
    point: Vec<f64>,
    lie: Vec<f64>,
    v: Vec<f64>,
    /// With [`Shared`] tapes: the Lie terms, then what the second tape takes from the first.
    carried: Vec<f64>,
}

impl DynController for ProgramController {
    fn variant(&self) -> ControllerVariant {
        self.variant
    }

    fn grids(&self) -> Option<&Grids> {
        self.grids.as_ref()
    }

    fn gains(&self) -> Gains {
        let mut rest = self.gains.as_slice();
        let per_output = self
            .compiled
            .description
            .relative_degrees
            .iter()
            .map(|&r| {
                let (head, tail) = rest.split_at(r);
                rest = tail;
                head.to_vec()
            })
            .collect();
        Gains::from_checked(per_output)
    }

    fn lie_terms(&self, state: &[f64]) -> OutputLieTerms {
        let mut scratch = self.scratch();
        self.lie_into(state, &mut scratch);
        let degrees = &self.compiled.description.relative_degrees;
        let (n, p) = (state.len(), degrees.len());
        let mut rest = &scratch.lie[..n];
        OutputLieTerms {
            derivatives: degrees
                .iter()
                .map(|&r| {
                    let (head, tail) = rest.split_at(r);
                    rest = tail;
                    head.to_vec()
                })
                .collect(),
            drift: scratch.lie[n..n + p].to_vec(),
            decoupling: scratch.lie[n + p..].to_vec(),
        }
    }

    fn control(&self, state: &[f64], reference: &[f64], mu: &mut [f64]) -> Result<(), Singularity> {
        self.control_into(state, reference, mu, &mut self.scratch())
    }

    fn start<'a>(
        &'a self,
        plant: &'a AnyPlant,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
    ) -> Result<Box<dyn DynRun + 'a>, ControlError> {
        let ours = &self.compiled.description;
        let theirs = plant.description();
        if let Some(detail) = ours.mismatch(theirs) {
            return Err(ControlError::PlantMismatch {
                what: "controller",
                expected: theirs.name.clone(),
                found: ours.name.clone(),
                detail,
            });
        }
        let simulated = match plant.downcast_ref::<ProgramPlant>() {
            Some(program) => Simulated::Program {
                compiled: program.compiled().clone(),
                registers: vec![0.0; program.compiled().registers()],
            },
            None => Simulated::Dynamic(plant),
        };
        // the exact controller of this very program: the plant's rhs shares its channels' work
        let shared = match &simulated {
            Simulated::Program { compiled, .. }
                if self.variant == ControllerVariant::Exact && compiled.same_as(&self.compiled) =>
            {
                Some(self.compiled.shared())
            }
            _ => None,
        };
        let mut scratch = self.scratch();
        if let Some(shared) = shared {
            let tapes = shared.stage.iter().chain(&shared.sample);
            let most = tapes.map(Tape::registers).max().unwrap_or(0);
            scratch
                .registers
                .resize(scratch.registers.len().max(most), 0.0);
            let carried = shared.stage[0]
                .n_outputs()
                .max(shared.sample[0].n_outputs());
            scratch.carried = vec![0.0; carried];
        }
        let recorded = shared.map_or(Vec::new(), |s| vec![0.0; s.sample[1].n_outputs()]);
        let parts = ProgramLoop {
            controller: self,
            simulated,
            scratch,
            recorded,
            shared,
        };
        Ok(Box::new(Run::new(
            parts,
            reference,
            initial_state,
            options,
            theirs,
        )?))
    }
}

/// The plant a program controller's run integrates.
enum Simulated<'a> {
    /// A program plant: its tapes, with buffers of our own.
    Program {
        compiled: Arc<Compiled>,
        registers: Vec<f64>,
    },
    /// Any other plant of the same shape, through its run-time interface.
    Dynamic(&'a AnyPlant),
}

/// A program controller on a plant, for [`Run`].
struct ProgramLoop<'a> {
    controller: &'a ProgramController,
    simulated: Simulated<'a>,
    scratch: Scratch,
    /// With [`Shared`] tapes: a sample's physical inputs, then `η`.
    recorded: Vec<f64>,
    /// The exact controller of the simulated program itself: its channels and Lie terms
    /// evaluated together with the plant's right-hand side, or with the record's values.
    shared: Option<&'a Shared>,
}

/// μ at `state` through a pair of [`Shared`] tapes: the first's Lie terms give μ, the second
/// then its results into `out` (unchanged if the law refuses).
fn shared_law(
    controller: &ProgramController,
    scratch: &mut Scratch,
    [first, second]: &[Tape; 2],
    state: &[f64],
    eta_ref: &[f64],
    mu: &mut [f64],
    out: &mut [f64],
) -> Result<(), Singularity> {
    let c = &controller.compiled;
    let Scratch {
        registers,
        lie,
        v,
        carried,
        ..
    } = scratch;
    let carried = &mut carried[..first.n_outputs()];
    first.eval([state, &[], &c.parameters, &[]], registers, carried);
    // the Lie terms (as many as the unshared path's buffer holds), then the passed values
    let (terms, passed) = carried.split_at(lie.len());
    controller.law(terms, v, eta_ref, mu)?;
    second.eval([state, mu, &c.parameters, passed], registers, out);
    Ok(())
}

impl LoopParts for ProgramLoop<'_> {
    fn n_states(&self) -> usize {
        self.controller.compiled.description.n_states()
    }

    fn relative_degrees(&self) -> &[usize] {
        &self.controller.compiled.description.relative_degrees
    }

    fn control(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity> {
        self.controller
            .control_into(state, eta_ref, mu, &mut self.scratch)
    }

    fn control_and_rhs(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        dstate: &mut [f64],
    ) -> Result<(), Singularity> {
        let Some(shared) = self.shared else {
            return control_then_rhs(self, state, eta_ref, mu, dstate);
        };
        shared_law(
            self.controller,
            &mut self.scratch,
            &shared.stage,
            state,
            eta_ref,
            mu,
            dstate,
        )
    }

    fn control_and_record(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        inputs: &mut [f64],
        eta: &mut [f64],
    ) -> Result<(), Singularity> {
        let Some(shared) = self.shared else {
            return control_then_record(self, state, eta_ref, mu, inputs, eta);
        };
        shared_law(
            self.controller,
            &mut self.scratch,
            &shared.sample,
            state,
            eta_ref,
            mu,
            &mut self.recorded,
        )?;
        let (physical, output) = self.recorded.split_at(inputs.len());
        inputs.copy_from_slice(physical);
        eta.copy_from_slice(output);
        Ok(())
    }

    fn rhs(&mut self, state: &[f64], mu: &[f64], dstate: &mut [f64]) {
        match &mut self.simulated {
            Simulated::Program {
                compiled,
                registers,
            } => compiled
                .rhs
                .eval([state, mu, &compiled.parameters, &[]], registers, dstate),
            Simulated::Dynamic(plant) => plant.dynamic().rhs_into(state, mu, dstate),
        }
    }

    fn output(&mut self, state: &[f64], eta: &mut [f64]) {
        match &mut self.simulated {
            Simulated::Program {
                compiled,
                registers,
            } => compiled
                .output
                .eval([state, &[], &compiled.parameters, &[]], registers, eta),
            Simulated::Dynamic(plant) => plant.dynamic().output_into(state, eta),
        }
    }

    fn physical_inputs(&mut self, state: &[f64], mu: &[f64], out: &mut [f64]) {
        match &mut self.simulated {
            Simulated::Program {
                compiled,
                registers,
            } => compiled.physical_inputs.eval(
                [state, mu, &compiled.parameters, &[]],
                registers,
                out,
            ),
            Simulated::Dynamic(plant) => plant.dynamic().physical_inputs_into(state, mu, out),
        }
    }
}

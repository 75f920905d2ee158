//! Plants compiled from symbolic models (SPEC §8.4): Python derives the
//! extended system, its Lie terms and its atoms (§8.2, §8.3) and sends one
//! program (JSON, format `pmlrs-program` version 2, docs/spec.md §8.4); the
//! core validates it as hostile input and evaluates its register tapes with no
//! Python in the loop. Atoms are the groups of a run-time [`PrimitiveTable`](crate::PrimitiveTable),
//! so the three variants come from the same [`TableSource`](crate::TableSource) as the built-ins'.

mod controller;
mod native;
mod reference;
mod table;
mod tape;

use std::any::Any;
use std::collections::HashSet;
use std::sync::{Arc, OnceLock};

use serde_json::{Map, Value};

pub use native::MAX_NATIVE_INSTRS;
pub use reference::ProgramReference;
pub use tape::MAX_TAPE_OPS;

use self::controller::ProgramController;
use self::table::{AtomTable, ChannelOrder};
use self::tape::{Loads, Tape};
use crate::control_error::{check_vector, positive, python_float};
use crate::{
    Actuation, AnyPlant, Axis, Boundary, ControlError, ControllerVariant, DynController, DynPlant,
    Gains, Grids, MetricOutput, PlantDescription, PmlCoordinate,
};

/// The plant program version this core reads (2 added `actuation`, SPEC §6.6).
pub const PROGRAM_VERSION: u64 = 2;

/// The largest program text accepted.
pub const MAX_PROGRAM_BYTES: usize = 64 << 20;

/// How a program's tapes run (SPEC §8.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// Machine code compiled by Cranelift when the program is loaded (tapes it
    /// cannot compile are interpreted); the default.
    #[default]
    Native,
    /// The register interpreter: no compile time, the same numbers bit for bit.
    Interpreted,
}

impl Backend {
    /// Its name in Python: `"native"` or `"interpreted"`.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Native => "native",
            Backend::Interpreted => "interpreted",
        }
    }

    /// The backend named `name`.
    pub fn from_name(name: &str) -> Result<Self, ControlError> {
        [Backend::Native, Backend::Interpreted]
            .into_iter()
            .find(|b| b.name() == name)
            .ok_or_else(|| ControlError::UnknownBackend { name: name.into() })
    }
}

/// A validated program: the description, the parameter values and the tapes.
#[derive(Debug, Clone)]
pub(crate) struct Compiled {
    pub(crate) description: PlantDescription,
    pub(crate) parameters: Vec<f64>,
    /// The parameters (indices) that must be positive: a value of any other sign
    /// is refused as the plant's constructor refuses it (SPEC §8.4).
    pub(crate) positive: Vec<usize>,
    pub(crate) rhs: Tape,
    pub(crate) output: Tape,
    pub(crate) physical_inputs: Tape,
    /// The analytic channels, in the table's order (loads x, p).
    pub(crate) channels: Tape,
    /// η^(k), b and A row-major from the channels in the table's order (loads x, p, c).
    pub(crate) lie: Tape,
    /// The atoms as primitive groups.
    pub(crate) atoms: AtomTable,
    /// The exact controller's tapes sharing their work with the plant's, made when a run
    /// first needs them.
    shared: OnceLock<Shared>,
}

/// The exact controller's channels and Lie tape with the plant's tapes at one state, each
/// value computed once ([`tape::share`]): a `first` tape gives the Lie terms and what its
/// `second` needs.
#[derive(Debug, Clone)]
pub(crate) struct Shared {
    /// At a stage: the Lie terms, then `ẋ`.
    pub(crate) stage: [Tape; 2],
    /// At a sample of the record: the Lie terms, then the physical inputs and `η`.
    pub(crate) sample: [Tape; 2],
}

impl Compiled {
    /// Every tape.
    fn tapes_mut(&mut self) -> [&mut Tape; 5] {
        [
            &mut self.rhs,
            &mut self.output,
            &mut self.physical_inputs,
            &mut self.channels,
            &mut self.lie,
        ]
    }

    /// Every tape, in the order of [`tapes_mut`](Self::tapes_mut).
    fn tapes(&self) -> [&Tape; 5] {
        [
            &self.rhs,
            &self.output,
            &self.physical_inputs,
            &self.channels,
            &self.lie,
        ]
    }

    /// [`Shared`] tapes of this program (machine code if its own tapes are).
    pub(crate) fn shared(&self) -> &Shared {
        self.shared.get_or_init(|| {
            // machine code where the backend is native (a tape too long for it stays interpreted)
            let native = self.tapes().iter().any(|t| t.is_native());
            let pair = |then: &[&Tape]| {
                let (mut first, mut second) = tape::share(&self.channels, &self.lie, then);
                if native {
                    first.compile_native();
                    second.compile_native();
                }
                [first, second]
            };
            Shared {
                stage: pair(&[&self.rhs]),
                sample: pair(&[&self.physical_inputs, &self.output]),
            }
        })
    }

    /// Whether `other` computes what this program does: the same tapes and parameters.
    pub(crate) fn same_as(&self, other: &Self) -> bool {
        self.parameters == other.parameters && self.tapes() == other.tapes()
    }

    /// Registers enough for any of the tapes.
    pub(crate) fn registers(&self) -> usize {
        self.tapes()
            .iter()
            .map(|t| t.registers())
            .max()
            .unwrap_or(0)
    }
}

/// A plant defined by a program (SPEC §8), shared cheaply.
#[derive(Debug, Clone)]
pub struct ProgramPlant {
    source: Arc<str>,
    compiled: Arc<Compiled>,
}

impl ProgramPlant {
    /// Parses and validates `source` (a `pmlrs-program` JSON text), compiled to
    /// machine code ([`Backend::Native`]).
    pub fn from_json(source: &str) -> Result<Self, ControlError> {
        Self::from_json_with(source, Backend::Native)
    }

    /// [`from_json`](Self::from_json) with the tapes run by `backend`.
    pub fn from_json_with(source: &str, backend: Backend) -> Result<Self, ControlError> {
        let object = document(source, "pmlrs-program", PROGRAM_VERSION)?;
        let mut compiled = compile(&object)?;
        if backend == Backend::Native {
            compiled
                .tapes_mut()
                .into_iter()
                .for_each(Tape::compile_native);
        }
        Ok(Self {
            source: source.into(),
            compiled: Arc::new(compiled),
        })
    }

    /// [`Backend::Native`] if every tape runs as machine code.
    pub fn backend(&self) -> Backend {
        if self.compiled.tapes().iter().all(|t| t.is_native()) {
            Backend::Native
        } else {
            Backend::Interpreted
        }
    }

    /// The program text it was built from (for pickling).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The same program with other parameter values (a controller's belief, or a
    /// parameter study), validated like the program's own. Parameters are loads
    /// of the tapes, so the compiled tapes are shared, not compiled again.
    pub fn with_parameters(&self, values: &[f64]) -> Result<Self, ControlError> {
        let names = &self.compiled.description.parameter_names;
        check_vector("parameters", values, names)?;
        for &i in &self.compiled.positive {
            positive(&names[i], values[i])?;
        }
        let mut object = document(&self.source, "pmlrs-program", PROGRAM_VERSION)?;
        object.insert("parameters".into(), serde_json::json!(values));
        let mut compiled = Compiled::clone(&self.compiled);
        compiled.parameters = values.to_vec();
        Ok(Self {
            source: Value::Object(object).to_string().into(),
            compiled: Arc::new(compiled),
        })
    }

    pub(crate) fn compiled(&self) -> &Arc<Compiled> {
        &self.compiled
    }
}

impl PartialEq for ProgramPlant {
    fn eq(&self, other: &Self) -> bool {
        self.source == other.source
    }
}

impl DynPlant for ProgramPlant {
    fn description(&self) -> &PlantDescription {
        &self.compiled.description
    }

    fn parameter_values(&self) -> Vec<f64> {
        self.compiled.parameters.clone()
    }

    fn with_parameter_values(&self, values: &[f64]) -> Result<AnyPlant, ControlError> {
        Ok(AnyPlant::new(self.with_parameters(values)?))
    }

    fn rhs_into(&self, state: &[f64], mu: &[f64], dstate: &mut [f64]) {
        let c = &self.compiled;
        let mut registers = vec![0.0; c.rhs.registers()];
        c.rhs
            .eval([state, mu, &c.parameters, &[]], &mut registers, dstate);
    }

    fn output_into(&self, state: &[f64], eta: &mut [f64]) {
        let c = &self.compiled;
        let mut registers = vec![0.0; c.output.registers()];
        c.output
            .eval([state, &[], &c.parameters, &[]], &mut registers, eta);
    }

    fn physical_inputs_into(&self, state: &[f64], mu: &[f64], out: &mut [f64]) {
        let c = &self.compiled;
        let mut registers = vec![0.0; c.physical_inputs.registers()];
        c.physical_inputs
            .eval([state, mu, &c.parameters, &[]], &mut registers, out);
    }

    fn controller(
        &self,
        variant: ControllerVariant,
        grids: &Grids,
        gains: &Gains,
    ) -> Result<Arc<dyn DynController>, ControlError> {
        Ok(Arc::new(ProgramController::new(
            self.compiled.clone(),
            variant,
            grids,
            gains,
        )?))
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn dyn_eq(&self, other: &dyn DynPlant) -> bool {
        other.as_any().downcast_ref::<Self>() == Some(self)
    }
}

/// A malformed program.
fn bad(detail: String) -> ControlError {
    ControlError::Program { detail }
}

/// Field `key` of `object`.
fn field<'v>(object: &'v Map<String, Value>, key: &str) -> Result<&'v Value, ControlError> {
    object
        .get(key)
        .ok_or_else(|| bad(format!("'{key}' is missing")))
}

/// Field `key` as a list of strings.
fn strings(object: &Map<String, Value>, key: &str) -> Result<Vec<String>, ControlError> {
    let list = field(object, key)?
        .as_array()
        .ok_or_else(|| bad(format!("'{key}' must be a list of strings")))?;
    list.iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_str()
                .map(str::to_string)
                .ok_or_else(|| bad(format!("{key}[{i}] must be a string")))
        })
        .collect()
}

/// A non-negative integer (`what` names it).
fn count(value: &Value, what: &str) -> Result<usize, ControlError> {
    value.as_u64().map(|v| v as usize).ok_or_else(|| {
        bad(format!(
            "{what} must be a non-negative integer, got {value}"
        ))
    })
}

/// Field `key` as a list of non-negative integers.
fn counts(object: &Map<String, Value>, key: &str) -> Result<Vec<usize>, ControlError> {
    let list = field(object, key)?
        .as_array()
        .ok_or_else(|| bad(format!("'{key}' must be a list of integers")))?;
    list.iter()
        .enumerate()
        .map(|(i, v)| count(v, &format!("{key}[{i}]")))
        .collect()
}

/// Field `key` as a list of finite numbers.
fn numbers(value: &Value, what: &str) -> Result<Vec<f64>, ControlError> {
    let list = value
        .as_array()
        .ok_or_else(|| bad(format!("{what} must be a list of numbers")))?;
    list.iter()
        .enumerate()
        .map(|(i, v)| match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(bad(format!("{what}[{i}] must be a finite number, got {v}"))),
        })
        .collect()
}

/// Every name distinct.
fn distinct(names: &[String], key: &str) -> Result<(), ControlError> {
    let mut seen = HashSet::new();
    match names.iter().find(|n| !seen.insert(n.as_str())) {
        Some(n) => Err(bad(format!("{key} repeats '{n}'"))),
        None => Ok(()),
    }
}

/// A coordinate's SPEC §1 boundary: `"extrapolate"`, `"clamp"` or `["periodic", P]`.
fn boundary(value: &Value, what: &str) -> Result<Boundary, ControlError> {
    match value {
        Value::String(s) if s == "extrapolate" => Ok(Boundary::Extrapolate),
        Value::String(s) if s == "clamp" => Ok(Boundary::Clamp),
        Value::Array(items) if items.len() == 2 && items[0] == "periodic" => {
            match items[1].as_f64() {
                Some(period) => Ok(Boundary::Periodic { period }),
                None => Err(bad(format!("{what}: the period must be a number"))),
            }
        }
        _ => Err(bad(format!(
            "{what} must be \"extrapolate\", \"clamp\" or [\"periodic\", P], got {value}"
        ))),
    }
}

/// The JSON object of a program text of `format` and `version`, size-checked
/// before it is parsed.
fn document(source: &str, format: &str, version: u64) -> Result<Map<String, Value>, ControlError> {
    if source.len() > MAX_PROGRAM_BYTES {
        return Err(bad(format!(
            "{} bytes; at most {MAX_PROGRAM_BYTES}",
            source.len()
        )));
    }
    let value: Value =
        serde_json::from_str(source).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let Value::Object(object) = value else {
        return Err(bad("must be a JSON object".into()));
    };
    if field(&object, "format")? != format {
        return Err(bad(format!("'format' must be \"{format}\"")));
    }
    if field(&object, "version")? != version {
        return Err(bad(format!(
            "version {} is not supported (this pmlrs reads version {version})",
            field(&object, "version")?
        )));
    }
    Ok(object)
}

/// Validates the whole program (every index, length and grid) and builds it.
fn compile(object: &Map<String, Value>) -> Result<Compiled, ControlError> {
    let name = field(object, "name")?
        .as_str()
        .ok_or_else(|| bad("'name' must be a string".into()))?
        .to_string();
    let state_names = strings(object, "state_names")?;
    let input_names = strings(object, "input_names")?;
    let output_names = strings(object, "output_names")?;
    let physical_input_names = strings(object, "physical_input_names")?;
    let parameter_names = strings(object, "parameter_names")?;
    distinct(&state_names, "state_names")?;
    distinct(&parameter_names, "parameter_names")?;
    let (n, p) = (state_names.len(), input_names.len());
    if n == 0 || p == 0 {
        return Err(bad("a plant needs at least one state and one input".into()));
    }
    for (key, names) in [
        ("output_names", &output_names),
        ("physical_input_names", &physical_input_names),
    ] {
        if names.len() != p {
            return Err(bad(format!(
                "{key} must have one entry per input ({p}), got {}",
                names.len()
            )));
        }
    }
    let actuation = actuation(field(object, "actuation")?, n, p)?;
    let parameters = numbers(field(object, "parameters")?, "parameters")?;
    if parameters.len() != parameter_names.len() {
        return Err(bad(format!(
            "parameters must have one value per name ({}), got {}",
            parameter_names.len(),
            parameters.len()
        )));
    }
    // optional: a program without it has no parameter that must be positive
    let positive = match object.get("positive_parameters") {
        Some(_) => counts(object, "positive_parameters")?,
        None => Vec::new(),
    };
    let mut seen = HashSet::new();
    for &i in &positive {
        if i >= parameters.len() || !seen.insert(i) {
            return Err(bad(format!(
                "positive_parameters: {i} is repeated or not a parameter"
            )));
        }
        if parameters[i] <= 0.0 {
            return Err(bad(format!(
                "parameters[{i}] ({}) must be positive, got {}",
                parameter_names[i],
                python_float(parameters[i])
            )));
        }
    }
    let relative_degrees = counts(object, "relative_degrees")?;
    if relative_degrees.len() != p || relative_degrees.contains(&0) {
        return Err(bad(format!(
            "relative_degrees must be {p} integers >= 1, got {relative_degrees:?}"
        )));
    }
    if relative_degrees.iter().sum::<usize>() != n {
        return Err(bad(format!(
            "relative degrees {relative_degrees:?} must sum to the {n} states (full-state linearization)"
        )));
    }
    let position_outputs = counts(object, "position_outputs")?;
    let mut seen = HashSet::new();
    if let Some(&i) = position_outputs
        .iter()
        .find(|&&i| i >= p || !seen.insert(i))
    {
        return Err(bad(format!(
            "position_outputs: {i} is repeated or not an output (0 to {})",
            p - 1
        )));
    }
    // optional: a program without it has no downward outputs
    let downward_outputs = match object.get("downward_outputs") {
        Some(_) => counts(object, "downward_outputs")?,
        None => Vec::new(),
    };
    if let Some(&i) = downward_outputs.iter().find(|&&i| i >= p) {
        return Err(bad(format!(
            "downward_outputs: {i} is not an output (0 to {})",
            p - 1
        )));
    }
    let metric_outputs = metric_outputs(field(object, "metric_outputs")?, p)?;
    let coordinates = coordinates(field(object, "coordinates")?, &state_names)?;
    let atoms = AtomTable::parse(field(object, "atoms")?, &coordinates)?;
    let order: &ChannelOrder = atoms.order();
    let tapes = field(object, "tapes")?
        .as_object()
        .ok_or_else(|| bad("'tapes' must be an object".into()))?;
    if let Some(key) = tapes
        .keys()
        .find(|k| !["rhs", "output", "physical_inputs", "channels", "lie"].contains(&k.as_str()))
    {
        return Err(bad(format!("tapes has an unknown key '{key}'")));
    }
    let params = parameters.len();
    let k = order.len();
    let load = |states, inputs, channels| Loads {
        states,
        inputs,
        params,
        channels,
    };
    let tape = |key: &str, outputs: usize, loads: Loads| {
        Tape::parse(key, field(tapes, key)?, outputs, loads)
    };
    let rhs = tape("rhs", n, load(n, p, 0))?;
    let output = tape("output", p, load(n, 0, 0))?;
    let physical_inputs = tape("physical_inputs", p, load(n, p, 0))?;
    let mut channels = tape("channels", k, load(n, 0, 0))?;
    let mut lie = tape("lie", n + p + p * p, load(n, 0, k))?;
    channels.permute_outputs(order.to_table());
    lie.remap_channels(order.to_table());
    let description = PlantDescription {
        name,
        state_names,
        input_names,
        output_names,
        physical_input_names,
        actuation,
        parameter_names,
        relative_degrees,
        position_outputs,
        downward_outputs,
        metric_outputs,
        coordinates,
    };
    Ok(Compiled {
        description,
        parameters,
        positive,
        rhs,
        output,
        physical_inputs,
        channels,
        lie,
        atoms,
        shared: OnceLock::new(),
    })
}

/// One entry per physical input (SPEC §6.6): `["input", j]`, `["chain", [states...]]`
/// (distinct states) or `null` (not limitable).
fn actuation(value: &Value, n: usize, p: usize) -> Result<Vec<Actuation>, ControlError> {
    let list = value.as_array().filter(|l| l.len() == p).ok_or_else(|| {
        bad(format!(
            "'actuation' must be a list of one entry per input ({p})"
        ))
    })?;
    list.iter()
        .enumerate()
        .map(|(i, item)| {
            let what = format!("actuation[{i}]");
            match item.as_array().map(Vec::as_slice) {
                None if item.is_null() => Ok(Actuation::Fixed),
                Some([Value::String(kind), j]) if kind == "input" => {
                    let j = count(j, &what)?;
                    if j >= p {
                        return Err(bad(format!("{what}: {j} is not an input (0 to {})", p - 1)));
                    }
                    Ok(Actuation::Input(j))
                }
                Some([Value::String(kind), Value::Array(states)]) if kind == "chain" => {
                    let mut seen = HashSet::new();
                    let chain = states
                        .iter()
                        .map(|s| match count(s, &what)? {
                            s if s < n && seen.insert(s) => Ok(s),
                            s => Err(bad(format!("{what}: state {s} is repeated or not a state"))),
                        })
                        .collect::<Result<Vec<_>, _>>()?;
                    if chain.is_empty() {
                        return Err(bad(format!("{what}: a chain needs at least one state")));
                    }
                    Ok(Actuation::Chain(chain))
                }
                _ => Err(bad(format!(
                    "{what} must be [\"input\", j], [\"chain\", [states...]] or null, got {item}"
                ))),
            }
        })
        .collect()
}

/// `[[output, name], ...]`.
fn metric_outputs(value: &Value, p: usize) -> Result<Vec<MetricOutput>, ControlError> {
    let list = value
        .as_array()
        .ok_or_else(|| bad("'metric_outputs' must be a list of [output, name]".into()))?;
    list.iter()
        .enumerate()
        .map(|(i, item)| match item.as_array().map(Vec::as_slice) {
            Some([output, Value::String(name)]) => {
                let output = count(output, &format!("metric_outputs[{i}][0]"))?;
                if output >= p {
                    return Err(bad(format!(
                        "metric_outputs[{i}]: {output} is not an output (0 to {})",
                        p - 1
                    )));
                }
                Ok(MetricOutput {
                    output,
                    name: name.clone(),
                })
            }
            _ => Err(bad(format!(
                "metric_outputs[{i}] must be [output, name], got {item}"
            ))),
        })
        .collect()
}

/// The PML coordinates: distinct states in state order, each a valid SPEC §1 axis.
fn coordinates(value: &Value, states: &[String]) -> Result<Vec<PmlCoordinate>, ControlError> {
    let list = value
        .as_array()
        .ok_or_else(|| bad("'coordinates' must be a list".into()))?;
    let mut result: Vec<PmlCoordinate> = Vec::with_capacity(list.len().min(states.len()));
    for (i, item) in list.iter().enumerate() {
        let what = format!("coordinates[{i}]");
        let object = item
            .as_object()
            .ok_or_else(|| bad(format!("{what} must be an object")))?;
        let state = count(field(object, "state")?, &format!("{what}.state"))?;
        let Some(name) = states.get(state) else {
            return Err(bad(format!("{what}.state {state} is not a state")));
        };
        if field(object, "name")? != name.as_str() {
            return Err(bad(format!(
                "{what}.name must be the state's name '{name}'"
            )));
        }
        if result.last().is_some_and(|c| c.state >= state) {
            return Err(bad(format!(
                "{what}: coordinates must be distinct states in state order"
            )));
        }
        let boundary = boundary(field(object, "boundary")?, &format!("{what}.boundary"))?;
        let vertices = numbers(field(object, "vertices")?, &format!("{what}.vertices"))?;
        let grid = |source| ControlError::Grid {
            name: name.clone(),
            source,
        };
        let copy = crate::buffer::copy_of(&vertices, "vertices").map_err(grid)?;
        Axis::new(copy, boundary).map_err(grid)?;
        result.push(PmlCoordinate {
            name: name.clone(),
            state,
            boundary,
            default_vertices: vertices,
        });
    }
    Ok(result)
}

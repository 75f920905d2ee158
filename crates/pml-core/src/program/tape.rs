//! Register tapes (SPEC §8.4): straight-line programs of scalar operations,
//! each op writing its own register, as SymPy's common-subexpression
//! elimination leaves them. Validated once when loaded, then evaluated with no
//! allocation.

use serde_json::Value;

use crate::ControlError;

/// A one-argument function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unary {
    Neg,
    Sin,
    Cos,
    Tan,
    Tanh,
    Sinh,
    Cosh,
    Exp,
    Log,
    Sqrt,
    Abs,
    Asin,
    Acos,
    Atan,
}

impl Unary {
    const ALL: [(&'static str, Self); 14] = [
        ("neg", Self::Neg),
        ("sin", Self::Sin),
        ("cos", Self::Cos),
        ("tan", Self::Tan),
        ("tanh", Self::Tanh),
        ("sinh", Self::Sinh),
        ("cosh", Self::Cosh),
        ("exp", Self::Exp),
        ("log", Self::Log),
        ("sqrt", Self::Sqrt),
        ("abs", Self::Abs),
        ("asin", Self::Asin),
        ("acos", Self::Acos),
        ("atan", Self::Atan),
    ];

    #[inline(always)]
    fn apply(self, a: f64) -> f64 {
        match self {
            Self::Neg => -a,
            Self::Sin => a.sin(),
            Self::Cos => a.cos(),
            Self::Tan => a.tan(),
            Self::Tanh => a.tanh(),
            Self::Sinh => a.sinh(),
            Self::Cosh => a.cosh(),
            Self::Exp => a.exp(),
            Self::Log => a.ln(),
            Self::Sqrt => a.sqrt(),
            Self::Abs => a.abs(),
            Self::Asin => a.asin(),
            Self::Acos => a.acos(),
            Self::Atan => a.atan(),
        }
    }
}

/// A two-argument function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Atan2,
}

impl Binary {
    const ALL: [(&'static str, Self); 6] = [
        ("add", Self::Add),
        ("sub", Self::Sub),
        ("mul", Self::Mul),
        ("div", Self::Div),
        ("pow", Self::Pow),
        ("atan2", Self::Atan2),
    ];

    #[inline(always)]
    fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Self::Add => a + b,
            Self::Sub => a - b,
            Self::Mul => a * b,
            Self::Div => a / b,
            Self::Pow => a.powf(b),
            Self::Atan2 => a.atan2(b),
        }
    }
}

/// One operation; register arguments are indices of earlier ops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Op {
    /// State entry i.
    State(u32),
    /// Input entry i (μ).
    Input(u32),
    /// Parameter i.
    Param(u32),
    /// Primitive channel k (SPEC §8.3).
    Channel(u32),
    /// A finite constant.
    Const(f64),
    /// `f(a)`.
    Unary(Unary, u32),
    /// `f(a, b)`.
    Binary(Binary, u32, u32),
    /// `a^n`, integer n.
    PowI(u32, i32),
}

/// How many of each load a tape may use.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Loads {
    pub(crate) states: usize,
    pub(crate) inputs: usize,
    pub(crate) params: usize,
    pub(crate) channels: usize,
}

/// The most ops one tape may hold.
pub const MAX_TAPE_OPS: usize = 1 << 20;

/// A validated tape.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tape {
    ops: Box<[Op]>,
    outputs: Box<[u32]>,
}

/// A malformed program, naming where.
fn bad(detail: String) -> ControlError {
    ControlError::Program { detail }
}

impl Tape {
    /// Parses and validates tape `name` (JSON `{"ops": [...], "outputs": [...]}`)
    /// with `outputs` results and the loads `loads` allows.
    pub(crate) fn parse(
        name: &str,
        value: &Value,
        outputs: usize,
        loads: Loads,
    ) -> Result<Self, ControlError> {
        let object = value
            .as_object()
            .ok_or_else(|| bad(format!("tapes.{name} must be an object")))?;
        if let Some(key) = object.keys().find(|k| *k != "ops" && *k != "outputs") {
            return Err(bad(format!("tapes.{name} has an unknown key '{key}'")));
        }
        let raw_ops = object
            .get("ops")
            .and_then(Value::as_array)
            .ok_or_else(|| bad(format!("tapes.{name}.ops must be a list")))?;
        if raw_ops.len() > MAX_TAPE_OPS {
            return Err(bad(format!(
                "tapes.{name} has {} ops; at most {MAX_TAPE_OPS}",
                raw_ops.len()
            )));
        }
        let ops = raw_ops
            .iter()
            .enumerate()
            .map(|(i, op)| {
                parse_op(op, i, loads).map_err(|d| bad(format!("tapes.{name}.ops[{i}]: {d}")))
            })
            .collect::<Result<Box<[Op]>, _>>()?;
        let raw_outputs = object
            .get("outputs")
            .and_then(Value::as_array)
            .ok_or_else(|| bad(format!("tapes.{name}.outputs must be a list")))?;
        if raw_outputs.len() != outputs {
            return Err(bad(format!(
                "tapes.{name} must have {outputs} outputs, got {}",
                raw_outputs.len()
            )));
        }
        let outputs = raw_outputs
            .iter()
            .enumerate()
            .map(|(j, r)| {
                register(r, ops.len()).map_err(|d| bad(format!("tapes.{name}.outputs[{j}]: {d}")))
            })
            .collect::<Result<Box<[u32]>, _>>()?;
        Ok(Self { ops, outputs })
    }

    /// Number of registers [`eval`](Self::eval) needs.
    pub(crate) fn registers(&self) -> usize {
        self.ops.len()
    }

    /// Replaces every channel load `k` with `map[k]` (same count, reordered channels).
    pub(crate) fn remap_channels(&mut self, map: &[usize]) {
        for op in self.ops.iter_mut() {
            if let Op::Channel(k) = op {
                *k = map[*k as usize] as u32;
            }
        }
    }

    /// Reorders the results: old result j becomes result `map[j]`.
    pub(crate) fn permute_outputs(&mut self, map: &[usize]) {
        let mut outputs = self.outputs.clone();
        for (j, &r) in self.outputs.iter().enumerate() {
            outputs[map[j]] = r;
        }
        self.outputs = outputs;
    }

    /// Runs the tape on the loads, results into `out`; `registers` has at least
    /// [`registers`](Self::registers) entries, the loads their validated lengths.
    #[inline]
    pub(crate) fn eval(&self, loads: [&[f64]; 4], registers: &mut [f64], out: &mut [f64]) {
        let [x, u, p, c] = loads;
        let registers = &mut registers[..self.ops.len()];
        for i in 0..self.ops.len() {
            let value = match self.ops[i] {
                Op::State(k) => x[k as usize],
                Op::Input(k) => u[k as usize],
                Op::Param(k) => p[k as usize],
                Op::Channel(k) => c[k as usize],
                Op::Const(v) => v,
                Op::Unary(f, a) => f.apply(registers[a as usize]),
                Op::Binary(f, a, b) => f.apply(registers[a as usize], registers[b as usize]),
                Op::PowI(a, n) => registers[a as usize].powi(n),
            };
            registers[i] = value;
        }
        for (o, &r) in out.iter_mut().zip(self.outputs.iter()) {
            *o = registers[r as usize];
        }
    }
}

/// A register argument: an index below `before`.
fn register(value: &Value, before: usize) -> Result<u32, String> {
    match value.as_u64() {
        Some(r) if (r as usize) < before => Ok(r as u32),
        _ => Err(format!(
            "{value} is not an earlier register (0 to {})",
            before as i64 - 1
        )),
    }
}

/// A load index below `limit`.
fn index(value: &Value, limit: usize, what: &str) -> Result<u32, String> {
    match value.as_u64() {
        Some(k) if (k as usize) < limit => Ok(k as u32),
        _ => Err(format!("{what} index {value} is not below {limit}")),
    }
}

fn parse_op(value: &Value, i: usize, loads: Loads) -> Result<Op, String> {
    let items = value.as_array().ok_or("must be a list [name, args...]")?;
    let name = items
        .first()
        .and_then(Value::as_str)
        .ok_or("must start with the op's name")?;
    let args = &items[1..];
    let arity = |n: usize| {
        if args.len() == n {
            Ok(())
        } else {
            Err(format!("'{name}' takes {n} arguments, got {}", args.len()))
        }
    };
    let op = match name {
        "x" => {
            arity(1)?;
            Op::State(index(&args[0], loads.states, "state")?)
        }
        "u" => {
            arity(1)?;
            Op::Input(index(&args[0], loads.inputs, "input")?)
        }
        "p" => {
            arity(1)?;
            Op::Param(index(&args[0], loads.params, "parameter")?)
        }
        "c" => {
            arity(1)?;
            Op::Channel(index(&args[0], loads.channels, "channel")?)
        }
        "const" => {
            arity(1)?;
            match args[0].as_f64() {
                Some(v) if v.is_finite() => Op::Const(v),
                _ => return Err(format!("constant {} is not a finite number", args[0])),
            }
        }
        "powi" => {
            arity(2)?;
            let n = args[1]
                .as_i64()
                .and_then(|n| i32::try_from(n).ok())
                .ok_or_else(|| format!("exponent {} is not a 32-bit integer", args[1]))?;
            Op::PowI(register(&args[0], i)?, n)
        }
        _ => {
            if let Some(&(_, f)) = Unary::ALL.iter().find(|(n, _)| *n == name) {
                arity(1)?;
                Op::Unary(f, register(&args[0], i)?)
            } else if let Some(&(_, f)) = Binary::ALL.iter().find(|(n, _)| *n == name) {
                arity(2)?;
                Op::Binary(f, register(&args[0], i)?, register(&args[1], i)?)
            } else {
                return Err(format!("unknown op '{name}'"));
            }
        }
    };
    Ok(op)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn loads() -> Loads {
        Loads {
            states: 2,
            inputs: 1,
            params: 1,
            channels: 1,
        }
    }

    #[test]
    fn a_tape_evaluates_in_order() {
        // out = [x0 * sin(x1) + p0, u0^-2, c0]
        let tape = json!({"ops": [["x", 0], ["x", 1], ["sin", 1], ["mul", 0, 2], ["p", 0],
            ["add", 3, 4], ["u", 0], ["powi", 6, -2], ["c", 0]], "outputs": [5, 7, 8]});
        let tape = Tape::parse("t", &tape, 3, loads()).unwrap();
        let mut regs = vec![0.0; tape.registers()];
        let mut out = [0.0; 3];
        tape.eval([&[2.0, 0.5], &[4.0], &[1.0], &[7.0]], &mut regs, &mut out);
        assert_eq!(out, [2.0 * 0.5f64.sin() + 1.0, 1.0 / 16.0, 7.0]);
    }

    #[test]
    fn malformed_tapes_are_named() {
        let cases = [
            (
                json!({"ops": [["x", 2]], "outputs": [0]}),
                "tapes.t.ops[0]: state index 2 is not below 2",
            ),
            (
                json!({"ops": [["add", 0, 0]], "outputs": [0]}),
                "tapes.t.ops[0]: 0 is not an earlier register (0 to -1)",
            ),
            (
                json!({"ops": [["erf", 0]], "outputs": [0]}),
                "tapes.t.ops[0]: unknown op 'erf'",
            ),
            (
                json!({"ops": [["const", 1.0]], "outputs": [1]}),
                "tapes.t.outputs[0]: 1 is not an earlier register (0 to 0)",
            ),
            (
                json!({"ops": [["const", 1.0]], "outputs": []}),
                "tapes.t must have 1 outputs, got 0",
            ),
            (
                json!({"ops": [["sin"]], "outputs": [0]}),
                "tapes.t.ops[0]: 'sin' takes 1 arguments, got 0",
            ),
            (
                json!({"ops": [], "outputs": [], "x": 1}),
                "tapes.t has an unknown key 'x'",
            ),
        ];
        for (tape, message) in cases {
            let err = Tape::parse("t", &tape, 1, loads()).unwrap_err();
            assert_eq!(err.to_string(), format!("program: {message}"));
        }
    }
}

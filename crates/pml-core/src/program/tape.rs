//! Register tapes (SPEC §8.4): straight-line programs of scalar operations,
//! each op writing its own register, as SymPy's common-subexpression
//! elimination leaves them. Validated once when loaded, then evaluated with no
//! allocation.

use serde_json::Value;

use super::native::{self, Native};
use crate::ControlError;

/// One op of a tape as written: a load, a constant, or an instruction whose
/// operands are (still) indices of earlier ops.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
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
    /// A computation.
    Compute(Instr),
}

/// How an op's name builds its instruction.
type Unary = fn(u32) -> Instr;
type Binary = fn(u32, u32) -> Instr;

/// The one-argument ops by name.
const UNARY: [(&str, Unary); 14] = [
    ("neg", Instr::Neg),
    ("sin", Instr::Sin),
    ("cos", Instr::Cos),
    ("tan", Instr::Tan),
    ("tanh", Instr::Tanh),
    ("sinh", Instr::Sinh),
    ("cosh", Instr::Cosh),
    ("exp", Instr::Exp),
    ("log", Instr::Log),
    ("sqrt", Instr::Sqrt),
    ("abs", Instr::Abs),
    ("asin", Instr::Asin),
    ("acos", Instr::Acos),
    ("atan", Instr::Atan),
];

/// The two-argument ops by name.
const BINARY: [(&str, Binary); 6] = [
    ("add", Instr::Add),
    ("sub", Instr::Sub),
    ("mul", Instr::Mul),
    ("div", Instr::Div),
    ("pow", Instr::Pow),
    ("atan2", Instr::Atan2),
];

/// How many of each load a tape may use.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Loads {
    pub(crate) states: usize,
    pub(crate) inputs: usize,
    pub(crate) params: usize,
    pub(crate) channels: usize,
}

/// The most ops one tape may hold.
pub const MAX_TAPE_OPS: usize = 1 << 20;

/// One instruction of a compiled tape: operands index the register file
/// `[x | u | p | c | constants | results]`, the result goes to the next slot.
/// Loads and constants are slots, not instructions, and a product used once
/// by a sum is fused into it (same two roundings, one dispatch).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Instr {
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Pow(u32, u32),
    Atan2(u32, u32),
    PowI(u32, i32),
    /// `a·b + c`.
    MulAdd(u32, u32, u32),
    /// `a·b − c`.
    MulSub(u32, u32, u32),
    /// `c − a·b`.
    SubMul(u32, u32, u32),
    /// `a·b + c·d`.
    Dot(u32, u32, u32, u32),
    /// `a·b − c·d`.
    Cross(u32, u32, u32, u32),
    /// `sin a` into this slot and `cos a` into the next (one `sin_cos` call).
    SinCos(u32),
    /// The slot [`SinCos`](Self::SinCos) wrote; nothing to do.
    Filled,
    Neg(u32),
    Sin(u32),
    Cos(u32),
    Tan(u32),
    Tanh(u32),
    Sinh(u32),
    Cosh(u32),
    Exp(u32),
    Log(u32),
    Sqrt(u32),
    Abs(u32),
    Asin(u32),
    Acos(u32),
    Atan(u32),
}

impl Instr {
    /// Applies `f` to every operand.
    fn map_operands(&mut self, mut f: impl FnMut(u32) -> u32) {
        match self {
            Self::Add(a, b)
            | Self::Sub(a, b)
            | Self::Mul(a, b)
            | Self::Div(a, b)
            | Self::Pow(a, b)
            | Self::Atan2(a, b) => (*a, *b) = (f(*a), f(*b)),
            Self::MulAdd(a, b, c) | Self::MulSub(a, b, c) | Self::SubMul(a, b, c) => {
                (*a, *b, *c) = (f(*a), f(*b), f(*c))
            }
            Self::Dot(a, b, c, d) | Self::Cross(a, b, c, d) => {
                (*a, *b, *c, *d) = (f(*a), f(*b), f(*c), f(*d))
            }
            Self::Filled => {}
            Self::PowI(a, _)
            | Self::SinCos(a)
            | Self::Neg(a)
            | Self::Sin(a)
            | Self::Cos(a)
            | Self::Tan(a)
            | Self::Tanh(a)
            | Self::Sinh(a)
            | Self::Cosh(a)
            | Self::Exp(a)
            | Self::Log(a)
            | Self::Sqrt(a)
            | Self::Abs(a)
            | Self::Asin(a)
            | Self::Acos(a)
            | Self::Atan(a) => *a = f(*a),
        }
    }

    /// The operands, in order.
    fn operands(&self) -> Vec<u32> {
        let mut operands = Vec::with_capacity(4);
        let mut copy = *self;
        copy.map_operands(|a| {
            operands.push(a);
            a
        });
        operands
    }
}

/// A validated, compiled tape.
#[derive(Debug, Clone)]
pub(crate) struct Tape {
    instrs: Box<[Instr]>,
    /// The constants, copied in after the loads.
    constants: Box<[f64]>,
    /// The result slots.
    outputs: Box<[u32]>,
    loads: Loads,
    /// The same instructions as machine code, once [`compile_native`](Self::compile_native) made it.
    native: Option<Native>,
    /// The validated ops and their result ops, as written (what [`share`] combines).
    ops: Box<[Op]>,
    results: Box<[u32]>,
}

impl PartialEq for Tape {
    /// The same instructions (machine code or not: both compute the same).
    fn eq(&self, other: &Self) -> bool {
        (&self.instrs, &self.constants, &self.outputs, self.loads)
            == (&other.instrs, &other.constants, &other.outputs, other.loads)
    }
}

impl Loads {
    /// Slots taken by the loads.
    fn slots(&self) -> usize {
        self.states + self.inputs + self.params + self.channels
    }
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
        Ok(compile(&ops, &outputs, loads))
    }

    /// Number of registers [`eval`](Self::eval) needs: loads, constants, results.
    pub(crate) fn registers(&self) -> usize {
        self.loads.slots() + self.constants.len() + self.instrs.len()
    }

    /// Replaces every channel load `k` with `map[k]` (same count, reordered channels).
    pub(crate) fn remap_channels(&mut self, map: &[usize]) {
        let base = (self.loads.states + self.loads.inputs + self.loads.params) as u32;
        let end = base + self.loads.channels as u32;
        let remap = |slot: u32| {
            if (base..end).contains(&slot) {
                base + map[(slot - base) as usize] as u32
            } else {
                slot
            }
        };
        for instr in self.instrs.iter_mut() {
            instr.map_operands(remap);
        }
        for slot in self.outputs.iter_mut() {
            *slot = remap(*slot);
        }
        for op in self.ops.iter_mut() {
            if let Op::Channel(k) = op {
                *k = map[*k as usize] as u32;
            }
        }
    }

    /// Reorders the results: old result j becomes result `map[j]`.
    pub(crate) fn permute_outputs(&mut self, map: &[usize]) {
        let (mut outputs, mut results) = (self.outputs.clone(), self.results.clone());
        for (j, (&slot, &op)) in self.outputs.iter().zip(&self.results).enumerate() {
            (outputs[map[j]], results[map[j]]) = (slot, op);
        }
        (self.outputs, self.results) = (outputs, results);
    }

    /// Compiles the (final) instructions to machine code; the tape stays
    /// interpreted where that is not possible (see [`native::compile`]).
    pub(crate) fn compile_native(&mut self) {
        self.native = native::compile(&self.instrs, &self.constants, &self.outputs, self.loads);
    }

    /// Number of results.
    pub(crate) fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Whether [`eval`](Self::eval) runs machine code.
    pub(crate) fn is_native(&self) -> bool {
        self.native.is_some()
    }

    /// Runs the tape on the loads, results into `out`.
    ///
    /// `registers` needs [`registers`](Self::registers) entries and the loads
    /// their [`Loads`] lengths; both are checked once here, so the per-op
    /// accesses, validated when the tape was parsed, need no checks.
    #[inline]
    pub(crate) fn eval(&self, loads: [&[f64]; 4], registers: &mut [f64], out: &mut [f64]) {
        let limits = self.loads;
        let lengths = [limits.states, limits.inputs, limits.params, limits.channels];
        if registers.len() < self.registers() || loads.iter().zip(lengths).any(|(l, n)| l.len() < n)
        {
            out.fill(f64::NAN);
            return;
        }
        if let Some(native) = &self.native {
            if out.len() >= self.outputs.len() {
                // SAFETY: the loads' lengths were checked above and `out` holds every result.
                unsafe { native.call(loads, out) };
            } else {
                out.fill(f64::NAN);
            }
            return;
        }
        let mut slot = 0;
        for (load, n) in loads.iter().zip(lengths) {
            registers[slot..slot + n].copy_from_slice(&load[..n]);
            slot += n;
        }
        registers[slot..slot + self.constants.len()].copy_from_slice(&self.constants);
        let first = slot + self.constants.len();
        let r = registers.as_mut_ptr();
        // SAFETY: `compile` made every operand of instruction j a slot below
        // `first + j` (a load, a constant or an earlier result), and the length
        // of `registers` was checked above.
        unsafe {
            let g = |a: u32| *r.add(a as usize);
            for (j, instr) in self.instrs.iter().enumerate() {
                let value = match *instr {
                    Instr::Add(a, b) => g(a) + g(b),
                    Instr::Sub(a, b) => g(a) - g(b),
                    Instr::Mul(a, b) => g(a) * g(b),
                    Instr::Div(a, b) => g(a) / g(b),
                    Instr::Pow(a, b) => g(a).powf(g(b)),
                    Instr::Atan2(a, b) => g(a).atan2(g(b)),
                    Instr::PowI(a, n) => powi(g(a), n),
                    Instr::MulAdd(a, b, c) => g(a) * g(b) + g(c),
                    Instr::MulSub(a, b, c) => g(a) * g(b) - g(c),
                    Instr::SubMul(a, b, c) => g(c) - g(a) * g(b),
                    Instr::Dot(a, b, c, d) => g(a) * g(b) + g(c) * g(d),
                    Instr::Cross(a, b, c, d) => g(a) * g(b) - g(c) * g(d),
                    Instr::SinCos(a) => {
                        let (sin, cos) = g(a).sin_cos();
                        *r.add(first + j + 1) = cos;
                        sin
                    }
                    Instr::Filled => continue,
                    Instr::Neg(a) => -g(a),
                    Instr::Sin(a) => g(a).sin(),
                    Instr::Cos(a) => g(a).cos(),
                    Instr::Tan(a) => g(a).tan(),
                    Instr::Tanh(a) => g(a).tanh(),
                    Instr::Sinh(a) => g(a).sinh(),
                    Instr::Cosh(a) => g(a).cosh(),
                    Instr::Exp(a) => g(a).exp(),
                    Instr::Log(a) => g(a).ln(),
                    Instr::Sqrt(a) => g(a).sqrt(),
                    Instr::Abs(a) => g(a).abs(),
                    Instr::Asin(a) => g(a).asin(),
                    Instr::Acos(a) => g(a).acos(),
                    Instr::Atan(a) => g(a).atan(),
                };
                *r.add(first + j) = value;
            }
        }
        for (o, &k) in out.iter_mut().zip(self.outputs.iter()) {
            *o = registers[k as usize];
        }
    }
}

/// `a^n` by binary powering, the multiplications of compiler-rt's `__powidf2`
/// (what `f64::powi` calls for a run-time exponent) in its order, then `1/r`
/// for `n < 0`; the native backend unrolls the same sequence for its constant `n`.
#[inline]
pub(super) fn powi(mut a: f64, n: i32) -> f64 {
    let mut r = 1.0;
    let mut b = n;
    loop {
        if b & 1 != 0 {
            r *= a;
        }
        b /= 2;
        if b == 0 {
            break;
        }
        a *= a;
    }
    if n < 0 {
        1.0 / r
    } else {
        r
    }
}

/// Compiles validated `ops` (registers = op indices) into instructions over
/// the register file, fusing each product that only one sum or difference uses.
fn compile(ops: &[Op], outputs: &[u32], loads: Loads) -> Tape {
    let mut uses = vec![0usize; ops.len()];
    for op in ops {
        for a in arguments(op) {
            uses[a as usize] += 1;
        }
    }
    for &o in outputs {
        uses[o as usize] += 1;
    }
    let base = [
        0,
        loads.states,
        loads.states + loads.inputs,
        loads.states + loads.inputs + loads.params,
    ];
    let n_constants = ops.iter().filter(|op| matches!(op, Op::Const(_))).count();
    let first = loads.slots() + n_constants;
    let mut constants = Vec::with_capacity(n_constants);
    let mut instrs: Vec<Instr> = Vec::with_capacity(ops.len());
    // where each op's value lives; products waiting to be fused keep their operands
    let mut slot = vec![0u32; ops.len()];
    let mut pending: Vec<Option<(u32, u32)>> = vec![None; ops.len()];
    // arguments with both a sine and a cosine: the op index of each
    let mut trig: std::collections::HashMap<u32, [Option<usize>; 2]> = Default::default();
    for (i, op) in ops.iter().enumerate() {
        match *op {
            Op::Compute(Instr::Sin(a)) => trig.entry(a).or_default()[0].get_or_insert(i),
            Op::Compute(Instr::Cos(a)) => trig.entry(a).or_default()[1].get_or_insert(i),
            _ => continue,
        };
    }
    trig.retain(|_, [sin, cos]| sin.is_some() && cos.is_some());
    for (i, op) in ops.iter().enumerate() {
        let s = |a: u32| slot[a as usize];
        let fusable = |a: u32| pending[a as usize];
        let instr = match *op {
            Op::State(k) => {
                slot[i] = (base[0] + k as usize) as u32;
                continue;
            }
            Op::Input(k) => {
                slot[i] = (base[1] + k as usize) as u32;
                continue;
            }
            Op::Param(k) => {
                slot[i] = (base[2] + k as usize) as u32;
                continue;
            }
            Op::Channel(k) => {
                slot[i] = (base[3] + k as usize) as u32;
                continue;
            }
            Op::Const(v) => {
                slot[i] = (loads.slots() + constants.len()) as u32;
                constants.push(v);
                continue;
            }
            Op::Compute(Instr::Mul(a, b))
                if uses[i] == 1
                    && fusable(a).is_none()
                    && fusable(b).is_none()
                    && !outputs.contains(&(i as u32)) =>
            {
                pending[i] = Some((s(a), s(b)));
                continue;
            }
            Op::Compute(Instr::Add(a, b)) => match (fusable(a), fusable(b)) {
                (Some((p, q)), Some((u, v))) => Instr::Dot(p, q, u, v),
                (Some((p, q)), None) => Instr::MulAdd(p, q, s(b)),
                (None, Some((u, v))) => Instr::MulAdd(u, v, s(a)),
                (None, None) => Instr::Add(s(a), s(b)),
            },
            Op::Compute(Instr::Sub(a, b)) => match (fusable(a), fusable(b)) {
                (Some((p, q)), Some((u, v))) => Instr::Cross(p, q, u, v),
                (Some((p, q)), None) => Instr::MulSub(p, q, s(b)),
                (None, Some((u, v))) => Instr::SubMul(u, v, s(a)),
                (None, None) => Instr::Sub(s(a), s(b)),
            },
            Op::Compute(Instr::Sin(a) | Instr::Cos(a)) if trig.contains_key(&a) => {
                let [sin, cos] = trig[&a];
                let (sin, cos) = (sin.unwrap_or(i), cos.unwrap_or(i));
                if i == sin.min(cos) {
                    // the pair's first op: both values now, in two slots
                    emit_pending(a, &mut pending, &mut slot, &mut instrs, first);
                    let here = (first + instrs.len()) as u32;
                    instrs.push(Instr::SinCos(slot[a as usize]));
                    instrs.push(Instr::Filled);
                    slot[sin] = here;
                    slot[cos] = here + 1;
                }
                continue;
            }
            Op::Compute(mut instr) => {
                // a pending product used by anything else is computed first
                for a in instr.operands() {
                    emit_pending(a, &mut pending, &mut slot, &mut instrs, first);
                }
                instr.map_operands(|a| slot[a as usize]);
                instr
            }
        };
        slot[i] = (first + instrs.len()) as u32;
        instrs.push(instr);
    }
    Tape {
        instrs: instrs.into(),
        constants: constants.into(),
        outputs: outputs.iter().map(|&o| slot[o as usize]).collect(),
        loads,
        native: None,
        ops: ops.into(),
        results: outputs.into(),
    }
}

/// An op's value, for finding the ops of two tapes that compute the same one.
#[derive(PartialEq, Eq, Hash)]
enum Key {
    State(u32),
    Input(u32),
    Param(u32),
    Channel(u32),
    Const(u64),
    /// Operands are ops of the combined list; a sum's or product's in order (IEEE `+`
    /// and `·` commute exactly).
    Compute(Instr),
}

/// The ops of several tapes in one list, each value once, and which depend on μ.
#[derive(Default)]
struct Combined {
    ops: Vec<Op>,
    on_mu: Vec<bool>,
    index: std::collections::HashMap<Key, u32>,
}

impl Combined {
    /// Adds `tape`'s ops, its channel `k` read from the list's op `channels[k]` (those past
    /// the end stay loads); its result ops in the list.
    fn add(&mut self, tape: &Tape, channels: &[u32]) -> Vec<u32> {
        let mut here = Vec::with_capacity(tape.ops.len());
        for op in tape.ops.iter() {
            let op = match *op {
                Op::Channel(k) if (k as usize) < channels.len() => {
                    here.push(channels[k as usize]);
                    continue;
                }
                Op::Compute(mut instr) => {
                    instr.map_operands(|a| here[a as usize]);
                    Op::Compute(instr)
                }
                load => load,
            };
            here.push(self.insert(op));
        }
        tape.results.iter().map(|&r| here[r as usize]).collect()
    }

    fn insert(&mut self, op: Op) -> u32 {
        let key = match op {
            Op::State(k) => Key::State(k),
            Op::Input(k) => Key::Input(k),
            Op::Param(k) => Key::Param(k),
            Op::Channel(k) => Key::Channel(k),
            Op::Const(v) => Key::Const(v.to_bits()),
            Op::Compute(Instr::Add(a, b)) => Key::Compute(Instr::Add(a.min(b), a.max(b))),
            Op::Compute(Instr::Mul(a, b)) => Key::Compute(Instr::Mul(a.min(b), a.max(b))),
            Op::Compute(instr) => Key::Compute(instr),
        };
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let on_mu = match op {
            Op::Input(_) => true,
            Op::Compute(instr) => instr.operands().iter().any(|&a| self.on_mu[a as usize]),
            _ => false,
        };
        let i = self.ops.len() as u32;
        self.ops.push(op);
        self.on_mu.push(on_mu);
        self.index.insert(key, i);
        i
    }
}

/// The exact controller's `channels` and `lie` tapes and the plant's tapes `then` (loads x,
/// μ, p) at one state, as two tapes that compute each of their values once (SPEC §8.4):
/// `first` (loads x, p) gives the Lie tape's results from the channels, then the values
/// `then` needs that do not depend on μ; `second` (loads x, μ, p, and those values as its
/// channels) gives the results of every tape of `then`, in order. Every result is bit for
/// bit the tapes' own: the same operations on the same operands.
pub(crate) fn share(channels: &Tape, lie: &Tape, then: &[&Tape]) -> (Tape, Tape) {
    let mut all = Combined::default();
    let channel_results = all.add(channels, &[]);
    let lie_results = all.add(lie, &channel_results);
    let rhs_results: Vec<u32> = then.iter().flat_map(|t| all.add(t, &[])).collect();
    // the first tape: every op free of μ, in order
    let mut first_of = vec![u32::MAX; all.ops.len()];
    let mut first = Vec::new();
    for (i, op) in all.ops.iter().enumerate() {
        if !all.on_mu[i] {
            let mut op = *op;
            if let Op::Compute(instr) = &mut op {
                instr.map_operands(|a| first_of[a as usize]);
            }
            first_of[i] = first.len() as u32;
            first.push(op);
        }
    }
    // the second: the ops on μ, reading what is free of μ as loads (passed on if computed)
    let mut passed: Vec<u32> = Vec::new();
    let mut second_of = vec![u32::MAX; all.ops.len()];
    let mut second: Vec<Op> = Vec::new();
    let mut bring = |i: usize, second: &mut Vec<Op>, second_of: &mut Vec<u32>| {
        if second_of[i] == u32::MAX {
            let op = match all.ops[i] {
                Op::Compute(_) => {
                    passed.push(first_of[i]);
                    Op::Channel(passed.len() as u32 - 1)
                }
                load => load,
            };
            second_of[i] = second.len() as u32;
            second.push(op);
        }
        second_of[i]
    };
    for i in 0..all.ops.len() {
        if all.on_mu[i] {
            let mut op = all.ops[i];
            if let Op::Compute(instr) = &mut op {
                for a in instr.operands() {
                    bring(a as usize, &mut second, &mut second_of);
                }
                instr.map_operands(|a| second_of[a as usize]);
            }
            second_of[i] = second.len() as u32;
            second.push(op);
        }
    }
    let second_results: Vec<u32> = rhs_results
        .iter()
        .map(|&r| bring(r as usize, &mut second, &mut second_of))
        .collect();
    let first_results: Vec<u32> = lie_results
        .iter()
        .map(|&r| first_of[r as usize])
        .chain(passed.iter().copied())
        .collect();
    // every load any of the tapes reads (the channels become values of the first)
    let loads = then
        .iter()
        .chain([&lie])
        .fold(channels.loads, |l, t| Loads {
            states: l.states.max(t.loads.states),
            inputs: l.inputs.max(t.loads.inputs),
            params: l.params.max(t.loads.params),
            channels: 0,
        });
    (
        compile(&first, &first_results, Loads { inputs: 0, ..loads }),
        compile(
            &second,
            &second_results,
            Loads {
                channels: passed.len(),
                ..loads
            },
        ),
    )
}

/// Computes the product op `a` is waiting to fuse, if any (its value is needed as such).
fn emit_pending(
    a: u32,
    pending: &mut [Option<(u32, u32)>],
    slot: &mut [u32],
    instrs: &mut Vec<Instr>,
    first: usize,
) {
    if let Some((p, q)) = pending[a as usize].take() {
        slot[a as usize] = (first + instrs.len()) as u32;
        instrs.push(Instr::Mul(p, q));
    }
}

/// The register arguments of an op.
fn arguments(op: &Op) -> Vec<u32> {
    match op {
        Op::Compute(instr) => instr.operands(),
        _ => Vec::new(),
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
            Op::Compute(Instr::PowI(register(&args[0], i)?, n))
        }
        _ => {
            if let Some(&(_, make)) = UNARY.iter().find(|(n, _)| *n == name) {
                arity(1)?;
                Op::Compute(make(register(&args[0], i)?))
            } else if let Some(&(_, make)) = BINARY.iter().find(|(n, _)| *n == name) {
                arity(2)?;
                Op::Compute(make(register(&args[0], i)?, register(&args[1], i)?))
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
    fn shared_tapes_compute_each_value_once_and_the_same_results() {
        // channels: [cos x0, tan(p0 tanh x1)]; rhs (twice): [u0 cos x0, x1 + u0 tan(p0 tanh x1)·sin x0, x2]
        let both = Loads {
            states: 3,
            inputs: 0,
            params: 1,
            channels: 0,
        };
        let channels = json!({"ops": [["x", 0], ["cos", 0], ["p", 0], ["x", 1], ["tanh", 3],
            ["mul", 2, 4], ["tan", 5]], "outputs": [1, 6]});
        let rhs = json!({"ops": [["u", 0], ["x", 0], ["cos", 1], ["mul", 2, 0], ["x", 1], ["p", 0],
            ["tanh", 4], ["mul", 6, 5], ["tan", 7], ["sin", 1], ["mul", 0, 8], ["mul", 10, 9],
            ["add", 4, 11], ["x", 2]], "outputs": [3, 12, 13]});
        // lie: [c0 · x2, c1 + x0 · c0] (the channels substituted in)
        let lie = json!({"ops": [["c", 0], ["x", 2], ["mul", 0, 1], ["c", 1], ["x", 0], ["mul", 4, 0],
            ["add", 3, 5]], "outputs": [2, 6]});
        let channels = Tape::parse("channels", &channels, 2, both).unwrap();
        let lie = Tape::parse(
            "lie",
            &lie,
            2,
            Loads {
                channels: 2,
                ..both
            },
        )
        .unwrap();
        let rhs = Tape::parse("rhs", &rhs, 3, Loads { inputs: 1, ..both }).unwrap();
        let (first, second) = share(&channels, &lie, &[&rhs, &rhs]);
        let transcendental = |t: &Tape| {
            t.instrs
                .iter()
                .filter(|i| {
                    matches!(
                        i,
                        Instr::Cos(_)
                            | Instr::Sin(_)
                            | Instr::SinCos(_)
                            | Instr::Tan(_)
                            | Instr::Tanh(_)
                    )
                })
                .count()
        };
        // cos and sin of x0 as one sin_cos, tanh and tan once; none left for the second tape
        assert_eq!((transcendental(&first), transcendental(&second)), (3, 0));
        for (x, u) in [([0.3, -1.2, 4.0], 2.5), ([-2.0, 0.7, 0.0], -0.1)] {
            let p = [1.1];
            let run = |t: &Tape, loads: [&[f64]; 4], out: &mut [f64]| {
                t.eval(loads, &mut vec![0.0; t.registers()], out)
            };
            let (mut c, mut l, mut dx) = ([0.0; 2], [0.0; 2], [0.0; 3]);
            run(&channels, [&x, &[], &p, &[]], &mut c);
            run(&lie, [&x, &[], &p, &c], &mut l);
            run(&rhs, [&x, &[u], &p, &[]], &mut dx);
            let mut carried = vec![0.0; first.n_outputs()];
            run(&first, [&x, &[], &p, &[]], &mut carried);
            let mut shared = [0.0; 6];
            run(&second, [&x, &[u], &p, &carried[2..]], &mut shared);
            assert_eq!(carried[..2], l);
            assert_eq!(shared[..3], dx);
            assert_eq!(shared[3..], dx);
        }
    }

    #[test]
    fn fused_instructions_round_as_the_ops_do() {
        // x0·x1 + x2 (fused), sin x0 · cos x0 − that (one sin_cos, fused), x0² + x1² (a dot)
        let tape = json!({"ops": [["x", 0], ["x", 1], ["mul", 0, 1], ["x", 2], ["add", 2, 3],
            ["sin", 0], ["cos", 0], ["mul", 5, 6], ["sub", 7, 4], ["mul", 0, 0], ["mul", 1, 1],
            ["add", 9, 10], ["neg", 2]], "outputs": [4, 8, 11, 12]});
        let loads = Loads {
            states: 3,
            ..Loads::default()
        };
        let tape = Tape::parse("t", &tape, 4, loads).unwrap();
        let (a, b, c) = (0.3f64, -1.7f64, 2.9f64);
        let mut regs = vec![0.0; tape.registers()];
        let mut out = [0.0; 4];
        tape.eval([&[a, b, c], &[], &[], &[]], &mut regs, &mut out);
        let sum = a * b + c;
        assert_eq!(out, [sum, a.sin() * a.cos() - sum, a * a + b * b, -(a * b)]);
        // loads and constants take no instructions; each fused pair is one
        assert_eq!(tape.instrs.len(), 7, "{:?}", tape.instrs);
    }

    /// Both backends' results, bit for bit (NaNs of any payload equal).
    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    /// Every op once (and the fused forms), over three states and a parameter.
    fn every_op() -> Value {
        let mut ops = vec![
            json!(["x", 0]),
            json!(["x", 1]),
            json!(["x", 2]),
            json!(["p", 0]),
        ];
        let names = UNARY
            .iter()
            .map(|(n, _)| *n)
            .chain(BINARY.iter().map(|(n, _)| *n));
        for (i, name) in names.enumerate() {
            let unary = UNARY.iter().any(|(n, _)| *n == name);
            if unary {
                ops.push(json!([name, i % 4]));
            } else {
                ops.push(json!([name, i % 4, (i + 1) % 4]));
            }
        }
        ops.extend([
            json!(["powi", 1, 2]),
            json!(["powi", 2, 7]),
            json!(["powi", 0, 0]),
            json!(["powi", 3, -8]),
        ]);
        let n = ops.len();
        ops.extend([
            json!(["powi", 0, -3]),
            json!(["mul", 0, 1]),
            json!(["add", n + 1, 2]),
            json!(["mul", 1, 2]),
            json!(["mul", 0, 3]),
            json!(["sub", n + 3, n + 4]),
            json!(["sin", 2]),
            json!(["cos", 2]),
            json!(["const", 0.25]),
        ]);
        let outputs: Vec<usize> = (4..ops.len())
            .filter(|&i| i != n + 1 && i != n + 3 && i != n + 4)
            .collect();
        json!({"ops": ops, "outputs": outputs})
    }

    #[test]
    fn machine_code_computes_what_the_interpreter_does() {
        let source = every_op();
        let outputs = source["outputs"].as_array().unwrap().len();
        let loads = Loads {
            states: 3,
            params: 1,
            ..Loads::default()
        };
        let interpreted = Tape::parse("t", &source, outputs, loads).unwrap();
        let mut native = interpreted.clone();
        native.compile_native();
        assert!(native.is_native(), "Cranelift compiles on this machine");
        assert_eq!(native, interpreted);
        let mut regs = vec![0.0; interpreted.registers()];
        let points = [
            [0.3, -1.7, 2.9, 0.5],
            [-0.9, 0.4, -2.2, 1.5],
            [1.0, 0.0, -0.0, -3.0],
            [f64::NAN, 1e300, -1e-300, f64::INFINITY],
        ];
        for x in points {
            let (mut a, mut b) = (vec![0.0; outputs], vec![0.0; outputs]);
            interpreted.eval([&x[..3], &[], &x[3..], &[]], &mut regs, &mut a);
            native.eval([&x[..3], &[], &x[3..], &[]], &mut regs, &mut b);
            assert!(same_bits(&a, &b), "{x:?}: {a:?} vs {b:?}");
        }
        // short loads are refused by both, as NaN results
        let mut out = vec![0.0; outputs];
        native.eval([&[1.0], &[], &[0.5], &[]], &mut regs, &mut out);
        assert!(out.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn powi_is_std_powi_bit_for_bit() {
        let mut x = 0.37f64;
        for n in [
            -40,
            -7,
            -3,
            -2,
            -1,
            0,
            1,
            2,
            3,
            4,
            5,
            8,
            13,
            31,
            64,
            i32::MAX,
            i32::MIN,
        ] {
            for a in [
                x,
                -x,
                1.0 + x,
                1e-3 * x,
                -7.5,
                0.0,
                -0.0,
                f64::INFINITY,
                f64::NAN,
            ] {
                let (mine, std) = (powi(a, n), a.powi(std::hint::black_box(n)));
                assert!(
                    mine.to_bits() == std.to_bits() || (mine.is_nan() && std.is_nan()),
                    "{a}^{n}: {mine} vs {std}"
                );
            }
            x = (x * 1.7 + 0.11) % 1.3;
        }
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

//! Native code for register tapes (SPEC §8.4): a validated [`Tape`](super::tape)
//! compiled once by Cranelift into a straight-line machine function, so an RK4
//! stage pays no per-op dispatch. The function does exactly what the
//! interpreter does, op for op, with the same two roundings in every fused op and
//! the same `std` functions for the transcendental ones (called, not inlined), so
//! the two backends agree bit for bit.

use std::sync::Arc;

use cranelift_codegen::ir::{
    types, AbiParam, FuncRef, InstBuilder, MemFlagsData, StackSlotData, StackSlotKind, Value,
};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{Linkage, Module};

use super::tape::{Instr, Loads};

/// Tapes with more instructions than this stay interpreted: compile time grows
/// faster than the gain once the function no longer fits the caches.
pub const MAX_NATIVE_INSTRS: usize = 100_000;

/// `out = f(x, u, p, c)`; every pointer holds what the tape's [`Loads`] and outputs say.
type Entry = unsafe extern "C" fn(*const f64, *const f64, *const f64, *const f64, *mut f64);

/// The compiled code of one tape, kept alive (and freed) with it.
pub(crate) struct Native {
    entry: Entry,
    _code: Arc<Code>,
}

impl Native {
    /// Runs the function.
    ///
    /// # Safety
    /// `loads[i]` must hold at least the tape's load counts and `out` its outputs.
    #[inline]
    pub(crate) unsafe fn call(&self, loads: [&[f64]; 4], out: &mut [f64]) {
        (self.entry)(
            loads[0].as_ptr(),
            loads[1].as_ptr(),
            loads[2].as_ptr(),
            loads[3].as_ptr(),
            out.as_mut_ptr(),
        );
    }
}

impl Clone for Native {
    fn clone(&self) -> Self {
        Self {
            entry: self.entry,
            _code: Arc::clone(&self._code),
        }
    }
}

impl std::fmt::Debug for Native {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Native")
    }
}

/// The JIT module owning the executable memory; freed when the last tape goes.
struct Code(Option<JITModule>);

// SAFETY: after `finalize_definitions` the module is never used again but to free
// its memory on drop; the code it holds is pure (reads its arguments, writes `out`).
unsafe impl Send for Code {}
unsafe impl Sync for Code {}

impl Drop for Code {
    fn drop(&mut self) {
        if let Some(module) = self.0.take() {
            // SAFETY: every `Native` holding a pointer into this module holds an
            // `Arc<Code>`, so none is left when this runs.
            unsafe { module.free_memory() };
        }
    }
}

/// The one-argument `std` functions the code calls, by symbol.
const UNARY: [(&str, extern "C" fn(f64) -> f64); 11] = [
    ("pmlrs_sin", sin),
    ("pmlrs_cos", cos),
    ("pmlrs_tan", tan),
    ("pmlrs_tanh", tanh),
    ("pmlrs_sinh", sinh),
    ("pmlrs_cosh", cosh),
    ("pmlrs_exp", exp),
    ("pmlrs_ln", ln),
    ("pmlrs_asin", asin),
    ("pmlrs_acos", acos),
    ("pmlrs_atan", atan),
];

macro_rules! unary {
    ($($name:ident),*) => {$(
        extern "C" fn $name(x: f64) -> f64 {
            x.$name()
        }
    )*};
}
unary!(sin, cos, tan, tanh, sinh, cosh, exp, ln, asin, acos, atan);

extern "C" fn powf(x: f64, y: f64) -> f64 {
    x.powf(y)
}

extern "C" fn atan2(y: f64, x: f64) -> f64 {
    y.atan2(x)
}

/// `sin x` into `out[0]`, `cos x` into `out[1]`, as the interpreter's `sin_cos`.
extern "C" fn sin_cos(x: f64, out: *mut f64) {
    let (s, c) = x.sin_cos();
    // SAFETY: the code passes a 16-byte stack slot of its own.
    unsafe {
        *out = s;
        *out.add(1) = c;
    }
}

/// The operand and the [`UNARY`] function of a one-argument call.
fn unary_call(instr: Instr) -> Option<(u32, usize)> {
    let (a, i) = match instr {
        Instr::Sin(a) => (a, 0),
        Instr::Cos(a) => (a, 1),
        Instr::Tan(a) => (a, 2),
        Instr::Tanh(a) => (a, 3),
        Instr::Sinh(a) => (a, 4),
        Instr::Cosh(a) => (a, 5),
        Instr::Exp(a) => (a, 6),
        Instr::Log(a) => (a, 7),
        Instr::Asin(a) => (a, 8),
        Instr::Acos(a) => (a, 9),
        Instr::Atan(a) => (a, 10),
        _ => return None,
    };
    Some((a, i))
}

/// Compiles a tape (its instructions over the register file `[x | u | p | c |
/// constants | results]`); `None` if the tape is too long or Cranelift is not
/// available for this CPU, and the interpreter runs it.
pub(crate) fn compile(
    instrs: &[Instr],
    constants: &[f64],
    outputs: &[u32],
    loads: Loads,
) -> Option<Native> {
    if instrs.len() > MAX_NATIVE_INSTRS {
        return None;
    }
    // Cranelift asserts on what it considers its own bugs; a tape that trips one
    // is interpreted instead of ending the process.
    std::panic::catch_unwind(|| build(instrs, constants, outputs, loads))
        .ok()
        .flatten()
}

/// The function being built and its register file as SSA values: loads are
/// read on first use, constants materialised on first use, results in order.
struct Emit<'a> {
    b: FunctionBuilder<'a>,
    slots: Vec<Option<Value>>,
    /// The entry's parameters: x, u, p, c, out.
    params: Vec<Value>,
    counts: [usize; 4],
    constants: &'a [f64],
}

impl Emit<'_> {
    fn n_loads(&self) -> usize {
        self.counts.iter().sum()
    }

    /// The value of register `s`.
    fn get(&mut self, s: u32) -> Value {
        let s = s as usize;
        if let Some(v) = self.slots[s] {
            return v;
        }
        let n_loads = self.n_loads();
        let v = if s < n_loads {
            let (mut kind, mut k) = (0, s);
            while k >= self.counts[kind] {
                k -= self.counts[kind];
                kind += 1;
            }
            let base = self.params[kind];
            self.b
                .ins()
                .load(types::F64, MemFlagsData::trusted(), base, (8 * k) as i32)
        } else {
            self.b.ins().f64const(self.constants[s - n_loads])
        };
        self.slots[s] = Some(v);
        v
    }

    /// The result of calling `f`.
    fn call(&mut self, f: FuncRef, args: &[Value]) -> Value {
        let inst = self.b.ins().call(f, args);
        self.b.inst_results(inst)[0]
    }
}

fn build(instrs: &[Instr], constants: &[f64], outputs: &[u32], loads: Loads) -> Option<Native> {
    let mut flags = settings::builder();
    flags.set("opt_level", "speed").ok()?;
    let isa = cranelift_native::builder()
        .ok()?
        .finish(settings::Flags::new(flags))
        .ok()?;
    let mut jit = JITBuilder::with_isa(isa, cranelift_module::default_libcall_names());
    for (name, f) in UNARY {
        jit.symbol(name, f as *const u8);
    }
    jit.symbol(
        "pmlrs_powf",
        powf as extern "C" fn(f64, f64) -> f64 as *const u8,
    );
    jit.symbol(
        "pmlrs_atan2",
        atan2 as extern "C" fn(f64, f64) -> f64 as *const u8,
    );
    jit.symbol(
        "pmlrs_sin_cos",
        sin_cos as extern "C" fn(f64, *mut f64) as *const u8,
    );
    let mut module = JITModule::new(jit);
    let pointer = module.target_config().pointer_type();

    let signature = |module: &JITModule, params: &[types::Type], returns: &[types::Type]| {
        let mut s = module.make_signature();
        s.params.extend(params.iter().map(|&t| AbiParam::new(t)));
        s.returns.extend(returns.iter().map(|&t| AbiParam::new(t)));
        s
    };
    let f64_1 = signature(&module, &[types::F64], &[types::F64]);
    let f64_2 = signature(&module, &[types::F64, types::F64], &[types::F64]);
    let sin_cos_sig = signature(&module, &[types::F64, pointer], &[]);
    let entry_sig = signature(&module, &[pointer; 5], &[]);

    let mut import = |name: &str, sig| module.declare_function(name, Linkage::Import, sig).ok();
    let unary_ids = UNARY
        .iter()
        .map(|(name, _)| import(name, &f64_1))
        .collect::<Option<Vec<_>>>()?;
    let powf_id = import("pmlrs_powf", &f64_2)?;
    let atan2_id = import("pmlrs_atan2", &f64_2)?;
    let sin_cos_id = import("pmlrs_sin_cos", &sin_cos_sig)?;
    let entry_id = module
        .declare_function("tape", Linkage::Local, &entry_sig)
        .ok()?;

    let mut context = module.make_context();
    context.func.signature = entry_sig;
    let frontend = module.target_config();
    let mut builder_context = FunctionBuilderContext::new();
    let mut b = FunctionBuilder::new(&mut context.func, &mut builder_context);
    let block = b.create_block();
    b.append_block_params_for_function_params(block);
    b.switch_to_block(block);
    let params = b.block_params(block).to_vec();
    let unary_refs: Vec<FuncRef> = unary_ids
        .iter()
        .map(|&id| module.declare_func_in_func(id, b.func))
        .collect();
    let powf_ref = module.declare_func_in_func(powf_id, b.func);
    let atan2_ref = module.declare_func_in_func(atan2_id, b.func);
    let sin_cos_ref = module.declare_func_in_func(sin_cos_id, b.func);
    let pair = b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 16, 3));

    let counts = [loads.states, loads.inputs, loads.params, loads.channels];
    let first = counts.iter().sum::<usize>() + constants.len();
    let mut e = Emit {
        b,
        slots: vec![None; first + instrs.len()],
        params,
        counts,
        constants,
    };
    for (j, &instr) in instrs.iter().enumerate() {
        let result = match instr {
            Instr::Add(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.b.ins().fadd(x, y)
            }
            Instr::Sub(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.b.ins().fsub(x, y)
            }
            Instr::Mul(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.b.ins().fmul(x, y)
            }
            Instr::Div(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.b.ins().fdiv(x, y)
            }
            Instr::Pow(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.call(powf_ref, &[x, y])
            }
            Instr::Atan2(a, c) => {
                let (x, y) = (e.get(a), e.get(c));
                e.call(atan2_ref, &[x, y])
            }
            Instr::PowI(a, n) => {
                // the multiplications of `tape::powi`, unrolled for this constant n
                let mut a = e.get(a);
                let mut r: Option<Value> = None;
                let mut b = n;
                loop {
                    if b & 1 != 0 {
                        r = Some(match r {
                            Some(r) => e.b.ins().fmul(r, a),
                            None => a,
                        });
                    }
                    b /= 2;
                    if b == 0 {
                        break;
                    }
                    a = e.b.ins().fmul(a, a);
                }
                let r = match r {
                    Some(r) => r,
                    None => e.b.ins().f64const(1.0),
                };
                if n < 0 {
                    let one = e.b.ins().f64const(1.0);
                    e.b.ins().fdiv(one, r)
                } else {
                    r
                }
            }
            Instr::MulAdd(a, c, d) => {
                let (x, y, z) = (e.get(a), e.get(c), e.get(d));
                let p = e.b.ins().fmul(x, y);
                e.b.ins().fadd(p, z)
            }
            Instr::MulSub(a, c, d) => {
                let (x, y, z) = (e.get(a), e.get(c), e.get(d));
                let p = e.b.ins().fmul(x, y);
                e.b.ins().fsub(p, z)
            }
            Instr::SubMul(a, c, d) => {
                let (x, y, z) = (e.get(a), e.get(c), e.get(d));
                let p = e.b.ins().fmul(x, y);
                e.b.ins().fsub(z, p)
            }
            Instr::Dot(a, c, d, f) => {
                let (x, y, z, w) = (e.get(a), e.get(c), e.get(d), e.get(f));
                let p = e.b.ins().fmul(x, y);
                let q = e.b.ins().fmul(z, w);
                e.b.ins().fadd(p, q)
            }
            Instr::Cross(a, c, d, f) => {
                let (x, y, z, w) = (e.get(a), e.get(c), e.get(d), e.get(f));
                let p = e.b.ins().fmul(x, y);
                let q = e.b.ins().fmul(z, w);
                e.b.ins().fsub(p, q)
            }
            Instr::SinCos(a) => {
                let x = e.get(a);
                let address = e.b.ins().stack_addr(pointer, pair, 0);
                e.b.ins().call(sin_cos_ref, &[x, address]);
                let flags = MemFlagsData::trusted();
                let s = e.b.ins().load(types::F64, flags, address, 0);
                let c = e.b.ins().load(types::F64, flags, address, 8);
                e.slots[first + j + 1] = Some(c);
                s
            }
            Instr::Filled => continue,
            Instr::Neg(a) => {
                let x = e.get(a);
                e.b.ins().fneg(x)
            }
            Instr::Sqrt(a) => {
                let x = e.get(a);
                e.b.ins().sqrt(x)
            }
            Instr::Abs(a) => {
                let x = e.get(a);
                e.b.ins().fabs(x)
            }
            other => {
                let (a, i) = unary_call(other)?;
                let x = e.get(a);
                e.call(unary_refs[i], &[x])
            }
        };
        e.slots[first + j] = Some(result);
    }
    for (o, &s) in outputs.iter().enumerate() {
        let v = e.get(s);
        let out = e.params[4];
        e.b.ins()
            .store(MemFlagsData::trusted(), v, out, (8 * o) as i32);
    }
    e.b.ins().return_(&[]);
    e.b.seal_all_blocks();
    e.b.finalize(frontend);
    module.define_function(entry_id, &mut context).ok()?;
    module.clear_context(&mut context);
    module.finalize_definitions().ok()?;
    let code = module.get_finalized_function(entry_id);
    // SAFETY: the function was declared with `entry_sig`: five pointers, no result,
    // the platform's C calling convention (the module's default).
    let entry: Entry = unsafe { std::mem::transmute::<*const u8, Entry>(code) };
    Some(Native {
        entry,
        _code: Arc::new(Code(Some(module))),
    })
}

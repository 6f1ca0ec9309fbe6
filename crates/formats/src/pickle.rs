//! Just enough of Python's pickle protocol (2–5) to read and write the dictionaries of numpy arrays
//! that GMR and similar tools save, without running Python.
//!
//! No maintained crate reads numpy arrays from pickles (`serde-pickle` refuses the `numpy` globals
//! they are built from), so this is a small stack machine: it knows the opcodes Python emits for
//! dicts, lists, tuples, numbers, strings and bytes, and interprets exactly two globals —
//! `numpy.core.multiarray._reconstruct` (with its `BUILD` state) and `numpy.dtype` (and their
//! `numpy._core` spelling of numpy 2), plus `numpy.core.numeric._frombuffer` of protocol 5. Any
//! other global is refused: unpickling never executes anything.

use std::collections::HashMap;

/// A value decoded from a pickle.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    List(Vec<Value>),
    Tuple(Vec<Value>),
    Dict(Vec<(Value, Value)>),
    Array(NdArray),
    /// Intermediate objects: a known global, a dtype, an array still waiting for its `BUILD`.
    Global(String),
    DType(String),
    PendingArray,
}

/// A numpy array: shape and values (converted to `f64`).
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

impl Value {
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Self::Dict(items) => items.iter().find(|(k, _)| matches!(k, Value::Str(s) if s == key)).map(|(_, v)| v),
            _ => None,
        }
    }

    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::Int(i) => Some(*i as f64),
            Self::Float(f) => Some(*f),
            Self::Array(a) if a.data.len() == 1 => Some(a.data[0]),
            _ => None,
        }
    }
}

const KNOWN_GLOBALS: &[&str] = &[
    "numpy.core.multiarray._reconstruct",
    "numpy._core.multiarray._reconstruct",
    "numpy.ndarray",
    "numpy.dtype",
    "numpy.core.numeric._frombuffer",
    "numpy._core.numeric._frombuffer",
    "_codecs.encode",
];

/// Decodes a pickle. The error says which opcode at which byte offset went wrong.
pub fn load(bytes: &[u8]) -> Result<Value, String> {
    let mut stack: Vec<Value> = Vec::new();
    let mut marks: Vec<usize> = Vec::new();
    let mut memo: HashMap<u32, Value> = HashMap::new();
    let mut pos = 0usize;
    macro_rules! take {
        ($n:expr) => {{
            let n: usize = $n;
            let slice =
                bytes.get(pos..pos + n).ok_or_else(|| format!("pickle ends inside an argument at byte {pos}"))?;
            pos += n;
            slice
        }};
    }
    macro_rules! pop {
        () => {
            stack.pop().ok_or_else(|| format!("pickle stack underflow at byte {pos}"))?
        };
    }
    fn le_u32(b: &[u8]) -> u32 {
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }
    fn le_u64(b: &[u8]) -> usize {
        u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as usize
    }
    loop {
        let at = pos;
        let op = *take!(1).first().ok_or("empty pickle")?;
        match op {
            0x80 => {
                take!(1); // PROTO
            }
            0x95 => {
                take!(8); // FRAME
            }
            b'.' => return stack.pop().ok_or_else(|| "pickle stops with an empty stack".to_owned()),
            b'(' => marks.push(stack.len()),
            b'}' => stack.push(Value::Dict(Vec::new())),
            b']' => stack.push(Value::List(Vec::new())),
            b')' => stack.push(Value::Tuple(Vec::new())),
            b'N' => stack.push(Value::None),
            0x88 => stack.push(Value::Bool(true)),
            0x89 => stack.push(Value::Bool(false)),
            b'K' => stack.push(Value::Int(i64::from(take!(1)[0]))),
            b'M' => {
                let b = take!(2);
                stack.push(Value::Int(i64::from(u16::from_le_bytes([b[0], b[1]]))));
            }
            b'J' => stack.push(Value::Int(i64::from(le_u32(take!(4)) as i32))),
            0x8a => {
                let n = usize::from(take!(1)[0]);
                let b = take!(n);
                if n > 8 {
                    return Err(format!("integer too large at byte {at}"));
                }
                let mut buf = if b.last().is_some_and(|x| x & 0x80 != 0) { [0xffu8; 8] } else { [0u8; 8] };
                buf[..n].copy_from_slice(b);
                stack.push(Value::Int(i64::from_le_bytes(buf)));
            }
            b'G' => {
                let b = take!(8);
                stack.push(Value::Float(f64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])));
            }
            0x8c => {
                let n = usize::from(take!(1)[0]);
                stack.push(Value::Str(utf8(take!(n), at)?));
            }
            b'X' => {
                let n = le_u32(take!(4)) as usize;
                stack.push(Value::Str(utf8(take!(n), at)?));
            }
            0x8d => {
                let n = le_u64(take!(8));
                stack.push(Value::Str(utf8(take!(n), at)?));
            }
            b'U' => {
                // SHORT_BINSTRING (protocol ≤ 2 `str`), read as latin-1.
                let n = usize::from(take!(1)[0]);
                stack.push(Value::Str(take!(n).iter().map(|&b| b as char).collect()));
            }
            b'T' => {
                let n = le_u32(take!(4)) as usize;
                stack.push(Value::Str(take!(n).iter().map(|&b| b as char).collect()));
            }
            b'C' => {
                let n = usize::from(take!(1)[0]);
                stack.push(Value::Bytes(take!(n).to_vec()));
            }
            b'B' => {
                let n = le_u32(take!(4)) as usize;
                stack.push(Value::Bytes(take!(n).to_vec()));
            }
            0x8e | 0x96 => {
                let n = le_u64(take!(8));
                stack.push(Value::Bytes(take!(n).to_vec()));
            }
            0x94 => {
                let value = stack.last().cloned().ok_or_else(|| format!("MEMOIZE on an empty stack at byte {at}"))?;
                memo.insert(memo.len() as u32, value);
            }
            b'q' => {
                let key = u32::from(take!(1)[0]);
                memo.insert(key, stack.last().cloned().ok_or("BINPUT on an empty stack")?);
            }
            b'r' => {
                let key = le_u32(take!(4));
                memo.insert(key, stack.last().cloned().ok_or("LONG_BINPUT on an empty stack")?);
            }
            b'h' => {
                let key = u32::from(take!(1)[0]);
                stack.push(memo.get(&key).cloned().ok_or_else(|| format!("unknown memo {key} at byte {at}"))?);
            }
            b'j' => {
                let key = le_u32(take!(4));
                stack.push(memo.get(&key).cloned().ok_or_else(|| format!("unknown memo {key} at byte {at}"))?);
            }
            b'0' => {
                pop!();
            }
            b'1' => {
                let mark = marks.pop().ok_or("POP_MARK without MARK")?;
                stack.truncate(mark);
            }
            b'2' => {
                let top = stack.last().cloned().ok_or("DUP on an empty stack")?;
                stack.push(top);
            }
            b't' => {
                let mark = marks.pop().ok_or_else(|| format!("TUPLE without MARK at byte {at}"))?;
                let items = stack.split_off(mark);
                stack.push(Value::Tuple(items));
            }
            0x85..=0x87 => {
                let n = usize::from(op - 0x84);
                if stack.len() < n {
                    return Err(format!("TUPLE{n} needs {n} items at byte {at}"));
                }
                let items = stack.split_off(stack.len() - n);
                stack.push(Value::Tuple(items));
            }
            b'l' => {
                let mark = marks.pop().ok_or("LIST without MARK")?;
                let items = stack.split_off(mark);
                stack.push(Value::List(items));
            }
            b'd' => {
                let mark = marks.pop().ok_or("DICT without MARK")?;
                let items = stack.split_off(mark);
                stack.push(Value::Dict(pairs(items)));
            }
            b'a' => {
                let item = pop!();
                match stack.last_mut() {
                    Some(Value::List(list)) => list.push(item),
                    _ => return Err(format!("APPEND to a non-list at byte {at}")),
                }
            }
            b'e' => {
                let mark = marks.pop().ok_or("APPENDS without MARK")?;
                let items = stack.split_off(mark);
                match stack.last_mut() {
                    Some(Value::List(list)) => list.extend(items),
                    _ => return Err(format!("APPENDS to a non-list at byte {at}")),
                }
            }
            b's' => {
                let value = pop!();
                let key = pop!();
                match stack.last_mut() {
                    Some(Value::Dict(dict)) => dict.push((key, value)),
                    _ => return Err(format!("SETITEM on a non-dict at byte {at}")),
                }
            }
            b'u' => {
                let mark = marks.pop().ok_or("SETITEMS without MARK")?;
                let items = stack.split_off(mark);
                match stack.last_mut() {
                    Some(Value::Dict(dict)) => dict.extend(pairs(items)),
                    _ => return Err(format!("SETITEMS on a non-dict at byte {at}")),
                }
            }
            b'c' => {
                let rest = &bytes[pos..];
                let mut lines = rest.splitn(3, |&b| b == b'\n');
                let module = utf8(lines.next().unwrap_or_default(), at)?;
                let name = utf8(lines.next().unwrap_or_default(), at)?;
                pos += module.len() + name.len() + 2;
                stack.push(global(&module, &name, at)?);
            }
            0x93 => {
                let name = pop!();
                let module = pop!();
                match (module, name) {
                    (Value::Str(module), Value::Str(name)) => stack.push(global(&module, &name, at)?),
                    _ => return Err(format!("STACK_GLOBAL needs two strings at byte {at}")),
                }
            }
            b'R' | 0x81 => {
                let args = pop!();
                let callable = pop!();
                stack.push(call(callable, args, at)?);
            }
            b'b' => {
                let state = pop!();
                let object = pop!();
                stack.push(build(object, state, at)?);
            }
            0x97 | 0x98 => return Err("out-of-band pickle buffers are not supported".into()),
            other => return Err(format!("unsupported pickle opcode 0x{other:02x} at byte {at}")),
        }
    }
}

fn utf8(bytes: &[u8], at: usize) -> Result<String, String> {
    String::from_utf8(bytes.to_vec()).map_err(|_| format!("invalid UTF-8 string at byte {at}"))
}

fn pairs(items: Vec<Value>) -> Vec<(Value, Value)> {
    let mut out = Vec::with_capacity(items.len() / 2);
    let mut iter = items.into_iter();
    while let (Some(k), Some(v)) = (iter.next(), iter.next()) {
        out.push((k, v));
    }
    out
}

fn global(module: &str, name: &str, at: usize) -> Result<Value, String> {
    let full = format!("{module}.{name}");
    if KNOWN_GLOBALS.contains(&full.as_str()) {
        Ok(Value::Global(full))
    } else {
        Err(format!("the pickle refers to `{full}` at byte {at}; only numpy arrays and plain Python values are read"))
    }
}

fn call(callable: Value, args: Value, at: usize) -> Result<Value, String> {
    let Value::Global(name) = callable else { return Err(format!("call of a non-global at byte {at}")) };
    let Value::Tuple(args) = args else { return Err(format!("call arguments are not a tuple at byte {at}")) };
    match name.rsplit('.').next().unwrap_or_default() {
        "_reconstruct" => Ok(Value::PendingArray),
        "dtype" => match args.first() {
            Some(Value::Str(code)) => Ok(Value::DType(code.clone())),
            _ => Err(format!("numpy.dtype without a type code at byte {at}")),
        },
        "_frombuffer" => {
            // (buffer, dtype, shape, order)
            match (args.first(), args.get(1), args.get(2)) {
                (Some(Value::Bytes(buffer)), Some(Value::DType(code)), Some(Value::Tuple(shape))) => {
                    let shape = shape_of(shape, at)?;
                    Ok(Value::Array(NdArray { data: decode(buffer, code, &shape, at)?, shape }))
                }
                _ => Err(format!("unexpected _frombuffer arguments at byte {at}")),
            }
        }
        "encode" => match args.first() {
            // protocol 2 bytes: _codecs.encode(latin-1 text, 'latin1')
            Some(Value::Str(text)) => Ok(Value::Bytes(text.chars().map(|c| c as u32 as u8).collect())),
            _ => Err(format!("unexpected _codecs.encode arguments at byte {at}")),
        },
        _ => Ok(Value::Global(name)),
    }
}

fn build(object: Value, state: Value, at: usize) -> Result<Value, String> {
    match object {
        Value::PendingArray => {
            // state = (version, shape, dtype, is_fortran, raw bytes)
            let Value::Tuple(items) = state else { return Err(format!("ndarray state is not a tuple at byte {at}")) };
            let (Some(Value::Tuple(shape)), Some(Value::DType(code)), Some(fortran), Some(raw)) =
                (items.get(1), items.get(2), items.get(3), items.get(4))
            else {
                return Err(format!("unexpected ndarray state at byte {at}"));
            };
            let raw = match raw {
                Value::Bytes(b) => b.clone(),
                Value::Str(s) => s.chars().map(|c| c as u32 as u8).collect(),
                _ => return Err(format!("ndarray data is not bytes at byte {at}")),
            };
            if matches!(fortran, Value::Bool(true)) {
                return Err(format!("Fortran-ordered arrays are not supported (byte {at})"));
            }
            let shape = shape_of(shape, at)?;
            Ok(Value::Array(NdArray { data: decode(&raw, code, &shape, at)?, shape }))
        }
        Value::DType(code) => {
            // state = (3, byte order, …); only little-endian or not-applicable is read.
            if let Value::Tuple(items) = &state
                && let Some(Value::Str(order)) = items.get(1)
                && order == ">"
            {
                return Err(format!("big-endian arrays are not supported (byte {at})"));
            }
            Ok(Value::DType(code))
        }
        other => Ok(other),
    }
}

fn shape_of(items: &[Value], at: usize) -> Result<Vec<usize>, String> {
    items
        .iter()
        .map(|v| match v {
            Value::Int(n) if *n >= 0 => Ok(*n as usize),
            _ => Err(format!("bad array shape at byte {at}")),
        })
        .collect()
}

fn decode(raw: &[u8], code: &str, shape: &[usize], at: usize) -> Result<Vec<f64>, String> {
    let count: usize = shape.iter().product();
    let (size, read): (usize, fn(&[u8]) -> f64) = match code {
        "f8" => (8, |b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8]))),
        "f4" => (4, |b| f64::from(f32::from_le_bytes(b.try_into().unwrap_or([0; 4])))),
        "i8" => (8, |b| i64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as f64),
        "i4" => (4, |b| f64::from(i32::from_le_bytes(b.try_into().unwrap_or([0; 4])))),
        other => return Err(format!("array dtype `{other}` is not supported (byte {at})")),
    };
    if raw.len() != count * size {
        return Err(format!(
            "array data has {} bytes, shape {shape:?} of {code} needs {} (byte {at})",
            raw.len(),
            count * size
        ));
    }
    Ok(raw.chunks_exact(size).map(read).collect())
}

/// Builds a protocol-4 pickle of a dict whose values are `None`, ints, or float64 arrays, the way
/// `pickle.dump` of numpy arrays does (`numpy.core.multiarray._reconstruct`, readable by numpy 1
/// and 2).
pub struct Writer {
    out: Vec<u8>,
}

/// A value [`Writer`] can store.
pub enum Out<'a> {
    None,
    Int(i64),
    /// float64 array of the given shape.
    Array(&'a [usize], &'a [f64]),
}

impl Writer {
    pub fn dict(entries: &[(&str, Out<'_>)]) -> Vec<u8> {
        let mut w = Self { out: vec![0x80, 4] };
        w.out.push(b'}');
        w.out.push(b'(');
        for (key, value) in entries {
            w.string(key);
            match value {
                Out::None => w.out.push(b'N'),
                Out::Int(i) => w.int(*i),
                Out::Array(shape, data) => w.array(shape, data),
            }
        }
        w.out.push(b'u');
        w.out.push(b'.');
        w.out
    }

    fn string(&mut self, s: &str) {
        self.out.push(b'X');
        self.out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        self.out.extend_from_slice(s.as_bytes());
    }

    fn int(&mut self, i: i64) {
        if let Ok(small) = i32::try_from(i) {
            self.out.push(b'J');
            self.out.extend_from_slice(&small.to_le_bytes());
        } else {
            self.out.push(0x8a);
            self.out.push(8);
            self.out.extend_from_slice(&i.to_le_bytes());
        }
    }

    fn global(&mut self, module: &str, name: &str) {
        self.out.push(b'c');
        self.out.extend_from_slice(module.as_bytes());
        self.out.push(b'\n');
        self.out.extend_from_slice(name.as_bytes());
        self.out.push(b'\n');
    }

    fn array(&mut self, shape: &[usize], data: &[f64]) {
        // _reconstruct(ndarray, (0,), b'b')
        self.global("numpy.core.multiarray", "_reconstruct");
        self.global("numpy", "ndarray");
        self.int(0);
        self.out.push(0x85);
        self.out.extend_from_slice(&[b'C', 1, b'b']);
        self.out.push(0x87);
        self.out.push(b'R');
        // state: (1, shape, dtype('f8', False, True) with state (3, '<', None, None, None, -1, -1, 0), False, raw)
        self.out.push(b'(');
        self.int(1);
        self.out.push(b'(');
        for &d in shape {
            self.int(d as i64);
        }
        self.out.push(b't');
        self.global("numpy", "dtype");
        self.string("f8");
        self.out.push(0x89);
        self.out.push(0x88);
        self.out.push(0x87);
        self.out.push(b'R');
        self.out.push(b'(');
        self.int(3);
        self.string("<");
        self.out.extend_from_slice(b"NNN");
        self.int(-1);
        self.int(-1);
        self.int(0);
        self.out.push(b't');
        self.out.push(b'b');
        self.out.push(0x89);
        let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.out.push(0x8e);
        self.out.extend_from_slice(&(raw.len() as u64).to_le_bytes());
        self.out.extend_from_slice(&raw);
        self.out.push(b't');
        self.out.push(b'b');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_reads_back_a_dict_of_arrays() {
        let data = [1.0, -2.5, 3.25, 4.0, 5.0, 6.0];
        let bytes = Writer::dict(&[("fps", Out::Int(30)), ("a", Out::Array(&[2, 3], &data)), ("n", Out::None)]);
        let value = load(&bytes).unwrap();
        assert_eq!(value.get("fps"), Some(&Value::Int(30)));
        assert_eq!(value.get("a"), Some(&Value::Array(NdArray { shape: vec![2, 3], data: data.to_vec() })));
        assert_eq!(value.get("n"), Some(&Value::None));
    }

    #[test]
    fn refuses_arbitrary_globals() {
        let bytes = b"\x80\x04cos\nsystem\n.";
        let err = load(bytes).unwrap_err();
        assert!(err.contains("os.system"), "{err}");
    }

    #[test]
    fn truncated_pickles_fail_cleanly() {
        let bytes = Writer::dict(&[("a", Out::Array(&[3], &[1.0, 2.0, 3.0]))]);
        for cut in [1, 5, 40, bytes.len() - 1] {
            assert!(load(&bytes[..cut]).is_err());
        }
    }
}

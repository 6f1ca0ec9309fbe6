//! TFLite model files, read with bounds checks.
//!
//! A TFLite file is a flatbuffer: tables reached through 32-bit offsets, each with a vtable of
//! 16-bit field offsets. The TFLite schema's generated Rust bindings ship only inside an inference
//! engine (tract), so the dozen tables a conversion needs are read here, every offset checked:
//! a corrupt or truncated file is a [`TfliteError`] naming the byte, never a panic or a read out of
//! bounds. Field numbers follow `tensorflow/lite/schema/schema.fbs`.

/// What can be wrong with a file given as a TFLite model.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TfliteError {
    #[error("not a TFLite model: {0}")]
    NotTflite(String),
    #[error("corrupt TFLite flatbuffer at byte {offset}: {what}")]
    Corrupt { offset: usize, what: String },
}

type Result<T> = std::result::Result<T, TfliteError>;

fn corrupt(offset: usize, what: impl Into<String>) -> TfliteError {
    TfliteError::Corrupt { offset, what: what.into() }
}

/// The bytes `[pos, pos + len)` of `buf`, or an error naming `pos`.
fn bytes<'a>(buf: &'a [u8], pos: usize, len: usize, what: &str) -> Result<&'a [u8]> {
    pos.checked_add(len).and_then(|end| buf.get(pos..end)).ok_or_else(|| {
        corrupt(pos, format!("{what} ({len} bytes) runs past the end of the file ({} bytes)", buf.len()))
    })
}

fn read_u16(buf: &[u8], pos: usize) -> Result<u16> {
    let b = bytes(buf, pos, 2, "a 16-bit field")?;
    Ok(u16::from_le_bytes([b[0], b[1]]))
}

fn read_u32(buf: &[u8], pos: usize) -> Result<u32> {
    let b = bytes(buf, pos, 4, "a 32-bit field")?;
    Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// A flatbuffer table: its position and its vtable's.
#[derive(Debug, Clone, Copy)]
pub struct Table<'a> {
    buf: &'a [u8],
    pos: usize,
    vtable: usize,
    vtable_len: usize,
}

/// A vector's elements: where they start and how many there are.
#[derive(Debug, Clone, Copy)]
struct Vector {
    start: usize,
    len: usize,
}

impl<'a> Table<'a> {
    fn at(buf: &'a [u8], pos: usize) -> Result<Self> {
        let soffset = read_u32(buf, pos)? as i32;
        let vtable = (pos as i64 - i64::from(soffset)) as usize;
        let vtable_len = usize::from(read_u16(buf, vtable)?);
        if vtable_len < 4 || vtable_len % 2 != 0 {
            return Err(corrupt(vtable, format!("a vtable of {vtable_len} bytes")));
        }
        bytes(buf, vtable, vtable_len, "a vtable")?;
        Ok(Self { buf, pos, vtable, vtable_len })
    }

    /// Where field `index` sits, `None` when the table leaves it out (its default).
    fn field(&self, index: usize) -> Result<Option<usize>> {
        let slot = 4 + 2 * index;
        if slot + 2 > self.vtable_len {
            return Ok(None);
        }
        let offset = usize::from(read_u16(self.buf, self.vtable + slot)?);
        Ok((offset != 0).then_some(self.pos + offset))
    }

    fn scalar_bytes<const N: usize>(&self, index: usize) -> Result<Option<[u8; N]>> {
        match self.field(index)? {
            None => Ok(None),
            Some(pos) => {
                let b = bytes(self.buf, pos, N, "a scalar field")?;
                Ok(Some(b.try_into().unwrap_or([0; N])))
            }
        }
    }

    pub fn i8(&self, index: usize, default: i8) -> Result<i8> {
        Ok(self.scalar_bytes::<1>(index)?.map_or(default, |b| b[0] as i8))
    }

    pub fn u8(&self, index: usize, default: u8) -> Result<u8> {
        Ok(self.scalar_bytes::<1>(index)?.map_or(default, |b| b[0]))
    }

    pub fn bool(&self, index: usize) -> Result<bool> {
        Ok(self.u8(index, 0)? != 0)
    }

    pub fn i32(&self, index: usize, default: i32) -> Result<i32> {
        Ok(self.scalar_bytes::<4>(index)?.map_or(default, i32::from_le_bytes))
    }

    pub fn u32(&self, index: usize, default: u32) -> Result<u32> {
        Ok(self.scalar_bytes::<4>(index)?.map_or(default, u32::from_le_bytes))
    }

    pub fn u64(&self, index: usize, default: u64) -> Result<u64> {
        Ok(self.scalar_bytes::<8>(index)?.map_or(default, u64::from_le_bytes))
    }

    /// The position an offset field points at.
    fn target(&self, index: usize) -> Result<Option<usize>> {
        let Some(pos) = self.field(index)? else { return Ok(None) };
        let offset = read_u32(self.buf, pos)? as usize;
        let target = pos + offset;
        if target >= self.buf.len() {
            return Err(corrupt(pos, format!("an offset to byte {target}, past the end ({} bytes)", self.buf.len())));
        }
        Ok(Some(target))
    }

    pub fn table(&self, index: usize) -> Result<Option<Table<'a>>> {
        self.target(index)?.map(|pos| Table::at(self.buf, pos)).transpose()
    }

    fn vector(&self, index: usize, element: usize) -> Result<Option<Vector>> {
        let Some(pos) = self.target(index)? else { return Ok(None) };
        let len = read_u32(self.buf, pos)? as usize;
        let total = len.checked_mul(element).ok_or_else(|| corrupt(pos, "a vector longer than memory"))?;
        bytes(self.buf, pos + 4, total, "a vector")?;
        Ok(Some(Vector { start: pos + 4, len }))
    }

    /// A vector of tables (empty when absent).
    pub fn tables(&self, index: usize) -> Result<Vec<Table<'a>>> {
        let Some(v) = self.vector(index, 4)? else { return Ok(Vec::new()) };
        (0..v.len)
            .map(|k| {
                let at = v.start + 4 * k;
                Table::at(self.buf, at + read_u32(self.buf, at)? as usize)
            })
            .collect()
    }

    /// A vector of 32-bit integers (empty when absent).
    pub fn i32s(&self, index: usize) -> Result<Vec<i32>> {
        let Some(v) = self.vector(index, 4)? else { return Ok(Vec::new()) };
        (0..v.len).map(|k| read_u32(self.buf, v.start + 4 * k).map(|x| x as i32)).collect()
    }

    /// A vector of bytes (empty when absent).
    pub fn bytes(&self, index: usize) -> Result<&'a [u8]> {
        let Some(v) = self.vector(index, 1)? else { return Ok(&[]) };
        bytes(self.buf, v.start, v.len, "a byte vector")
    }

    /// A string (empty when absent; bytes that are not UTF-8 are replaced).
    pub fn string(&self, index: usize) -> Result<String> {
        Ok(String::from_utf8_lossy(self.bytes(index)?).into_owned())
    }
}

/// Element types of tensors (`TensorType` in the schema).
pub mod tensor_type {
    pub const FLOAT32: i8 = 0;
    pub const FLOAT16: i8 = 1;
    pub const INT32: i8 = 2;
    pub const INT64: i8 = 4;

    pub fn name(t: i8) -> &'static str {
        match t {
            FLOAT32 => "float32",
            FLOAT16 => "float16",
            INT32 => "int32",
            3 => "uint8",
            INT64 => "int64",
            9 => "int8",
            7 => "int16",
            _ => "another type",
        }
    }
}

#[derive(Debug, Clone)]
pub struct Tensor {
    pub name: String,
    pub shape: Vec<i32>,
    pub element: i8,
    /// Index into [`Model::buffers`]; buffer 0 is the empty sentinel.
    pub buffer: usize,
}

#[derive(Debug, Clone)]
pub struct Operator<'a> {
    /// Index into [`Model::operator_codes`].
    pub opcode: usize,
    /// Tensor indices; −1 for an optional input left out.
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    /// The builtin options table (its type is the operator's), if any.
    pub options: Option<Table<'a>>,
}

#[derive(Debug, Clone)]
pub struct Subgraph<'a> {
    pub tensors: Vec<Tensor>,
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    pub operators: Vec<Operator<'a>>,
    pub name: String,
}

#[derive(Debug, Clone)]
pub struct OperatorCode {
    /// The builtin operator (`BuiltinOperator` in the schema); 32 is a custom one.
    pub builtin: i32,
    pub custom: String,
}

/// A TFLite model, borrowing the file's bytes.
#[derive(Debug, Clone)]
pub struct Model<'a> {
    pub version: u32,
    pub description: String,
    pub operator_codes: Vec<OperatorCode>,
    pub subgraphs: Vec<Subgraph<'a>>,
    /// Each buffer's bytes (inline, or after the flatbuffer for files over 2 GB).
    pub buffers: Vec<&'a [u8]>,
}

/// The file identifier TFLite writes at bytes 4..8.
pub const IDENTIFIER: &[u8; 4] = b"TFL3";

/// Whether `bytes` start like a TFLite file.
pub fn is_tflite(bytes: &[u8]) -> bool {
    bytes.get(4..8) == Some(IDENTIFIER.as_slice())
}

impl<'a> Model<'a> {
    pub fn parse(buf: &'a [u8]) -> Result<Self> {
        if buf.len() < 8 {
            return Err(TfliteError::NotTflite(format!("{} bytes, too short for a flatbuffer", buf.len())));
        }
        if !is_tflite(buf) {
            return Err(TfliteError::NotTflite(format!(
                "bytes 4..8 are {:?}, not the identifier \"TFL3\"",
                String::from_utf8_lossy(&buf[4..8])
            )));
        }
        let root = Table::at(buf, read_u32(buf, 0)? as usize)?;
        let operator_codes = root
            .tables(1)?
            .iter()
            .map(|c| {
                // The old 8-bit code saturates at 127 (PLACEHOLDER_FOR_GREATER_OP_CODES); the 32-bit one
                // is the real code in newer files and 0 in older ones.
                let deprecated = i32::from(c.i8(0, 0)?);
                let builtin = c.i32(3, 0)?;
                Ok(OperatorCode { builtin: deprecated.max(builtin), custom: c.string(1)? })
            })
            .collect::<Result<Vec<_>>>()?;
        let subgraphs = root.tables(2)?.iter().map(Subgraph::parse).collect::<Result<Vec<_>>>()?;
        let buffers = root
            .tables(4)?
            .iter()
            .map(|b| {
                let inline = b.bytes(0)?;
                let (offset, size) = (b.u64(1, 0)?, b.u64(2, 0)?);
                if inline.is_empty() && offset > 1 {
                    return bytes(buf, offset as usize, size as usize, "a buffer after the flatbuffer");
                }
                Ok(inline)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { version: root.u32(0, 0)?, description: root.string(3)?, operator_codes, subgraphs, buffers })
    }
}

impl<'a> Subgraph<'a> {
    fn parse(g: &Table<'a>) -> Result<Self> {
        let tensors = g
            .tables(0)?
            .iter()
            .map(|t| {
                Ok(Tensor {
                    shape: t.i32s(0)?,
                    element: t.i8(1, 0)?,
                    buffer: t.u32(2, 0)? as usize,
                    name: t.string(3)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let operators = g
            .tables(3)?
            .iter()
            .map(|op| {
                Ok(Operator {
                    opcode: op.u32(0, 0)? as usize,
                    inputs: op.i32s(1)?,
                    outputs: op.i32s(2)?,
                    options: if op.u8(3, 0)? == 0 { None } else { op.table(4)? },
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { tensors, inputs: g.i32s(1)?, outputs: g.i32s(2)?, operators, name: g.string(4)? })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_and_foreign_files_are_refused_by_name() {
        assert!(matches!(Model::parse(b"TFL3"), Err(TfliteError::NotTflite(_))));
        let err = Model::parse(b"\x08\0\0\0ONNXwhatever").unwrap_err().to_string();
        assert!(err.contains("not the identifier"), "{err}");
    }

    #[test]
    fn offsets_past_the_end_are_errors() {
        // Root offset 0x40 in an 12-byte file.
        let err = Model::parse(b"\x40\0\0\0TFL3\0\0\0\0").unwrap_err();
        assert!(matches!(err, TfliteError::Corrupt { offset: 64, .. }), "{err}");
    }
}

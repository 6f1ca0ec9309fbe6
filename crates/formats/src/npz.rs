//! Reading and writing `.npz` archives (numpy's zip of `.npy` arrays) with the errors understudy
//! wants: which file, which array, what shape or type was expected.

use std::fs::File;
use std::io::{BufReader, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use npyz::npz::{NpzArchive, NpzWriter};
use npyz::{DType, TypeStr, WriterBuilder};

use crate::{FormatError, Location, Result, atomic::write_atomically};

/// A numeric array read from an npz, converted to `f64`, with its shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// An npz archive open for reading.
pub struct NpzIn {
    path: PathBuf,
    archive: NpzArchive<BufReader<File>>,
}

impl NpzIn {
    pub fn open(path: &Path) -> Result<Self> {
        // A missing or unreadable file is that, not a damaged archive.
        let file = File::open(path).map_err(|e| FormatError::io(path, &e))?;
        let archive = NpzArchive::new(BufReader::new(file)).map_err(|e| {
            FormatError::new(
                path,
                None,
                format!("not an npz archive: {e}"),
                "the file must be a numpy .npz (a zip of .npy arrays)",
            )
        })?;
        Ok(Self { path: path.to_path_buf(), archive })
    }

    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.archive.array_names().map(str::to_owned).collect();
        names.sort();
        names
    }

    pub fn has(&self, key: &str) -> bool {
        self.archive.array_names().any(|n| n == key)
    }

    fn error(&self, key: &str, message: impl Into<String>, hint: impl Into<String>) -> FormatError {
        FormatError::new(&self.path, Some(Location::Key(key.to_owned())), message, hint)
    }

    /// A required numeric array of any float, integer or bool dtype, as `f64`.
    pub fn numeric(&mut self, key: &str) -> Result<Array> {
        self.numeric_opt(key)?.ok_or_else(|| {
            let present = self.names().join(", ");
            self.error(key, "array missing", format!("the archive holds: {present}"))
        })
    }

    pub fn numeric_opt(&mut self, key: &str) -> Result<Option<Array>> {
        let path = self.path.clone();
        let io_error = |e: std::io::Error| {
            FormatError::new(&path, Some(Location::Key(key.to_owned())), e.to_string(), "the archive may be truncated")
        };
        let Some(file) = self.archive.by_name(key).map_err(io_error)? else { return Ok(None) };
        let shape: Vec<usize> = file.shape().iter().map(|&d| d as usize).collect();
        let type_str = match file.dtype() {
            DType::Plain(t) => t.to_string(),
            other => {
                let message = format!("unsupported dtype {}", other.descr());
                return Err(FormatError::new(
                    &path,
                    Some(Location::Key(key.to_owned())),
                    message,
                    "expected a plain numeric array",
                ));
            }
        };
        let code = type_str.trim_start_matches(['<', '>', '|', '=']);
        let data: Vec<f64> = match code {
            "f8" => file.into_vec::<f64>().map_err(io_error)?,
            "f4" => file.into_vec::<f32>().map_err(io_error)?.into_iter().map(f64::from).collect(),
            "i8" => file.into_vec::<i64>().map_err(io_error)?.into_iter().map(|x| x as f64).collect(),
            "i4" => file.into_vec::<i32>().map_err(io_error)?.into_iter().map(f64::from).collect(),
            "u8" => file.into_vec::<u64>().map_err(io_error)?.into_iter().map(|x| x as f64).collect(),
            "u4" => file.into_vec::<u32>().map_err(io_error)?.into_iter().map(f64::from).collect(),
            "u1" | "b1" => file.into_vec::<u8>().map_err(io_error)?.into_iter().map(f64::from).collect(),
            _ => {
                let message = format!("dtype {type_str} is not numeric");
                return Err(FormatError::new(
                    &path,
                    Some(Location::Key(key.to_owned())),
                    message,
                    "expected float32/float64 or an integer type",
                ));
            }
        };
        Ok(Some(Array { shape, data }))
    }

    /// A required numeric array with a given shape; `None` in `expected` matches any length.
    pub fn shaped(&mut self, key: &str, expected: &[Option<usize>]) -> Result<Array> {
        let array = self.numeric(key)?;
        let fits = array.shape.len() == expected.len()
            && array.shape.iter().zip(expected).all(|(d, e)| e.is_none_or(|e| e == *d));
        if !fits {
            let want: Vec<String> = expected.iter().map(|e| e.map_or("N".to_owned(), |d| d.to_string())).collect();
            return Err(self.error(
                key,
                format!("shape {:?}, expected ({})", array.shape, want.join(", ")),
                "the file was written for another robot or by another tool",
            ));
        }
        Ok(array)
    }

    /// A string array (`<U…` or `|S…`), or a 0-d string.
    pub fn strings_opt(&mut self, key: &str) -> Result<Option<Vec<String>>> {
        let path = self.path.clone();
        let io_error = |e: std::io::Error| {
            FormatError::new(&path, Some(Location::Key(key.to_owned())), e.to_string(), "the archive may be truncated")
        };
        let Some(file) = self.archive.by_name(key).map_err(io_error)? else { return Ok(None) };
        let strings = file.into_vec::<String>().map_err(|e| {
            FormatError::new(
                &path,
                Some(Location::Key(key.to_owned())),
                format!("not a string array: {e}"),
                "expected a numpy array of str",
            )
        })?;
        Ok(Some(strings))
    }
}

/// An npz archive being written; nothing reaches `path` until [`NpzOut::finish`] succeeds.
pub struct NpzOut {
    path: PathBuf,
    arrays: Vec<(String, Entry)>,
}

enum Entry {
    F32(Vec<u64>, Vec<f32>),
    F64(Vec<u64>, Vec<f64>),
    I64(Vec<u64>, Vec<i64>),
    Strings(Vec<String>),
}

impl NpzOut {
    pub fn new(path: &Path) -> Self {
        Self { path: path.to_path_buf(), arrays: Vec::new() }
    }

    pub fn f32(&mut self, key: &str, shape: &[usize], data: Vec<f32>) -> &mut Self {
        self.arrays.push((key.to_owned(), Entry::F32(shape.iter().map(|&d| d as u64).collect(), data)));
        self
    }

    pub fn f64(&mut self, key: &str, shape: &[usize], data: Vec<f64>) -> &mut Self {
        self.arrays.push((key.to_owned(), Entry::F64(shape.iter().map(|&d| d as u64).collect(), data)));
        self
    }

    pub fn i64(&mut self, key: &str, shape: &[usize], data: Vec<i64>) -> &mut Self {
        self.arrays.push((key.to_owned(), Entry::I64(shape.iter().map(|&d| d as u64).collect(), data)));
        self
    }

    /// A 1-d numpy `str` array (`<U{longest}`).
    pub fn strings(&mut self, key: &str, values: &[String]) -> &mut Self {
        self.arrays.push((key.to_owned(), Entry::Strings(values.to_vec())));
        self
    }

    pub fn finish(self) -> Result<()> {
        let arrays = self.arrays;
        write_atomically(&self.path, |file| write_entries(file, &arrays))
    }
}

fn write_entries(file: &mut BufWriter<File>, arrays: &[(String, Entry)]) -> std::io::Result<()> {
    let mut npz = NpzWriter::new(SeekableWriter(file));
    // Stored, like `numpy.savez`: fast to write and to memory-map. Dated 1980-01-01 (zip's
    // epoch) rather than now, so the same motion always gives the same bytes (and hash).
    let options = zip::write::FileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::default());
    for (key, entry) in arrays {
        match entry {
            Entry::F32(shape, data) => {
                let mut w = npz.array::<f32>(key, options)?.default_dtype().shape(shape).begin_nd()?;
                w.extend(data.iter().copied())?;
                w.finish()?;
            }
            Entry::F64(shape, data) => {
                let mut w = npz.array::<f64>(key, options)?.default_dtype().shape(shape).begin_nd()?;
                w.extend(data.iter().copied())?;
                w.finish()?;
            }
            Entry::I64(shape, data) => {
                let mut w = npz.array::<i64>(key, options)?.default_dtype().shape(shape).begin_nd()?;
                w.extend(data.iter().copied())?;
                w.finish()?;
            }
            Entry::Strings(values) => {
                let longest = values.iter().map(|s| s.chars().count()).max().unwrap_or(1).max(1);
                let type_str = TypeStr::from_str(&format!("<U{longest}"))
                    .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
                let mut w = npz
                    .array::<str>(key, options)?
                    .dtype(DType::Plain(type_str))
                    .shape(&[values.len() as u64])
                    .begin_nd()?;
                for value in values {
                    w.push(value.as_str())?;
                }
                w.finish()?;
            }
        }
    }
    npz.zip_writer().finish()?;
    Ok(())
}

/// `&mut BufWriter<File>` as an owned `Write + Seek` for the zip writer.
struct SeekableWriter<'a>(&'a mut BufWriter<File>);

impl Write for SeekableWriter<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl Seek for SeekableWriter<'_> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.seek(pos)
    }
}

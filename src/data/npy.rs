//! A minimal reader and writer of NumPy's `.npy` format (version 1.0; 2.0 is also read), for
//! the little-endian C-order arrays a dataset holds: `<f4`, `<f8` and `<i8`.
//!
//! ## Reference
//! The format specification, `numpy.lib.format`: the magic `\x93NUMPY`, a major and minor
//! version byte, a little-endian header length (u16 in 1.0, u32 in 2.0), an ASCII Python dict
//! literal with `descr`, `fortran_order` and `shape`, padded with spaces and a final newline so
//! that the data starts at a multiple of 64 bytes, then the raw data.

use std::path::Path;

use crate::{Error, Result};

const MAGIC: &[u8] = b"\x93NUMPY";
const ALIGN: usize = 64;

/// An element type this module reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    F32,
    F64,
    I64,
}

impl Dtype {
    /// NumPy's type string.
    fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
            Dtype::I64 => "<i8",
        }
    }

    fn size(self) -> usize {
        match self {
            Dtype::F32 => 4,
            Dtype::F64 | Dtype::I64 => 8,
        }
    }
}

/// An array read from disk: its shape and its elements in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array<T> {
    pub shape: Vec<usize>,
    pub data: Vec<T>,
}

/// Writes `data` (C order) with `shape` as a `.npy` file of `<f4`.
pub(crate) fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<()> {
    let bytes = data
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect::<Vec<u8>>();
    write(path, Dtype::F32, shape, &bytes)
}

/// Writes `data` (C order) with `shape` as a `.npy` file of `<f8`.
pub fn write_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<()> {
    let bytes = data
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect::<Vec<u8>>();
    write(path, Dtype::F64, shape, &bytes)
}

/// Writes `data` (C order) with `shape` as a `.npy` file of `<i8`.
pub(crate) fn write_i64(path: &Path, shape: &[usize], data: &[i64]) -> Result<()> {
    let bytes = data
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect::<Vec<u8>>();
    write(path, Dtype::I64, shape, &bytes)
}

/// Reads a `.npy` file of `<f4`.
pub fn read_f32(path: &Path) -> Result<Array<f32>> {
    read(path, Dtype::F32, |b| {
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    })
}

/// Reads a `.npy` file of `<f8`.
pub(crate) fn read_f64(path: &Path) -> Result<Array<f64>> {
    read(path, Dtype::F64, |b| {
        f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
    })
}

/// Reads a `.npy` file of `<i8`.
pub fn read_i64(path: &Path) -> Result<Array<i64>> {
    read(path, Dtype::I64, |b| {
        i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
    })
}

fn write(path: &Path, dtype: Dtype, shape: &[usize], data: &[u8]) -> Result<()> {
    debug_assert_eq!(data.len(), shape.iter().product::<usize>() * dtype.size());
    let mut out = header(dtype, shape);
    out.extend_from_slice(data);
    std::fs::write(path, out).map_err(|e| Error::io(path, e))
}

/// The magic, version 1.0 and the padded header dict.
fn header(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_text}, }}",
        dtype.descr()
    );
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    dict.push_str(&" ".repeat(unpadded.next_multiple_of(ALIGN) - unpadded));
    dict.push('\n');
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

fn read<T>(path: &Path, want: Dtype, decode: impl Fn(&[u8]) -> T) -> Result<Array<T>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let corrupt = |message: String| Error::Corrupt {
        path: path.to_path_buf(),
        message,
    };
    let (dtype, shape, offset) = parse_header(&bytes).map_err(corrupt)?;
    if dtype != want {
        return Err(corrupt(format!(
            "holds '{}' values, expected '{}'",
            dtype.descr(),
            want.descr()
        )));
    }
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| corrupt(format!("shape {shape:?} is too large")))?;
    let data = &bytes[offset..];
    if data.len() != count * dtype.size() {
        return Err(corrupt(format!(
            "holds {} bytes of data, shape {shape:?} of '{}' needs {} (truncated or mismatched file)",
            data.len(),
            dtype.descr(),
            count * dtype.size()
        )));
    }
    let data = data.chunks_exact(dtype.size()).map(decode).collect();
    Ok(Array { shape, data })
}

/// Parses magic, version and header dict; returns the dtype, shape and data offset.
fn parse_header(bytes: &[u8]) -> std::result::Result<(Dtype, Vec<usize>, usize), String> {
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let major = bytes[MAGIC.len()];
    let (len, start) = match major {
        1 => {
            let at = MAGIC.len() + 2;
            (
                u16::from_le_bytes([bytes[at], bytes[at + 1]]) as usize,
                at + 2,
            )
        }
        2 | 3 => {
            let at = MAGIC.len() + 2;
            let raw = bytes.get(at..at + 4).ok_or("truncated header")?;
            let len = u32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]) as usize;
            (len, at + 4)
        }
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let dict = bytes
        .get(start..start + len)
        .ok_or("truncated header")
        .and_then(|b| std::str::from_utf8(b).map_err(|_| "header is not text"))?;
    let descr = dict_value(dict, "descr")?;
    let dtype = [Dtype::F32, Dtype::F64, Dtype::I64]
        .into_iter()
        .find(|d| descr == format!("'{}'", d.descr()))
        .ok_or_else(|| format!("unsupported dtype {descr}"))?;
    if dict_value(dict, "fortran_order")? != "False" {
        return Err("Fortran-order arrays are not supported".into());
    }
    let shape_text = dict_value(dict, "shape")?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("malformed shape {shape_text}"))?;
    let shape = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("malformed shape {shape_text}"))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok((dtype, shape, start + len))
}

/// The literal after `'key':` in a Python dict literal: up to the next top-level comma.
fn dict_value<'a>(dict: &'a str, key: &str) -> std::result::Result<&'a str, String> {
    let pattern = format!("'{key}':");
    let at = dict
        .find(&pattern)
        .ok_or_else(|| format!("header has no '{key}'"))?;
    let rest = dict[at + pattern.len()..].trim_start();
    let end = if rest.starts_with('(') {
        rest.find(')').map(|i| i + 1)
    } else {
        rest.find([',', '}'])
    }
    .ok_or_else(|| format!("malformed '{key}' in header"))?;
    Ok(rest[..end].trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_padded_to_64_bytes_and_end_in_a_newline() {
        for shape in [vec![3usize], vec![2, 1600], vec![0, 4], vec![]] {
            let h = header(Dtype::F32, &shape);
            assert_eq!(h.len() % 64, 0);
            assert_eq!(h.last(), Some(&b'\n'));
            let (dtype, parsed, offset) = parse_header(&h).unwrap();
            assert_eq!((dtype, parsed, offset), (Dtype::F32, shape, h.len()));
        }
    }

    #[test]
    fn reads_the_header_numpy_itself_writes() {
        // `np.save` of np.zeros((2, 3), '<f8') in numpy 1.26.
        let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
        let mut h = Vec::from(MAGIC);
        h.extend_from_slice(&[1, 0]);
        let padded = format!("{dict:<117}\n");
        h.extend_from_slice(&(padded.len() as u16).to_le_bytes());
        h.extend_from_slice(padded.as_bytes());
        assert_eq!(h.len(), 128);
        let (dtype, shape, offset) = parse_header(&h).unwrap();
        assert_eq!((dtype, shape, offset), (Dtype::F64, vec![2, 3], 128));
    }
}

//! NumPy `.npy` format version 1.0, written by hand: the magic string, a little-endian u16 header
//! length, a Python-dict header padded with spaces to a multiple of 64 bytes and ending in `\n`,
//! then the raw data (here `<f8`, C order).

use super::Traces;

/// Encodes a row-major `rows × cols` matrix of f64 as a `.npy` file.
pub fn encode_matrix(rows: usize, cols: usize, data_row_major: &[f64]) -> Vec<u8> {
    assert_eq!(
        data_row_major.len(),
        rows * cols,
        "npy: matrix size mismatch"
    );
    let mut out = header(rows, cols);
    let start = out.len();
    out.resize(start + data_row_major.len() * 8, 0);
    for (dst, x) in out[start..].chunks_exact_mut(8).zip(data_row_major) {
        dst.copy_from_slice(&x.to_le_bytes());
    }
    out
}

/// The magic string, version and padded header of a `rows × cols` `<f8` matrix, with room reserved
/// for its data.
fn header(rows: usize, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + header length (2) = 10 bytes before the dict.
    let unpadded = 10 + dict.len() + 1; // +1 for the final newline
    let total = unpadded.div_ceil(64) * 64;
    let header_len = total - 10;
    let mut out = Vec::with_capacity(total + rows * cols * 8);
    out.extend_from_slice(b"\x93NUMPY");
    out.push(1);
    out.push(0);
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// The traces as a matrix with one row per sample: column 0 is t (ms), then one column per trace,
/// the same layout as traces.csv.
pub fn encode_traces(traces: &Traces) -> Vec<u8> {
    let rows = traces.t.len();
    let cols = traces.columns.len() + 1;
    let mut out = header(rows, cols);
    let start = out.len();
    out.resize(start + rows * cols * 8, 0);
    let data = &mut out[start..];
    for (i, row) in data.chunks_exact_mut(cols * 8).enumerate() {
        let (t, rest) = row.split_at_mut(8);
        t.copy_from_slice(&traces.t[i].to_le_bytes());
        for (dst, col) in rest.chunks_exact_mut(8).zip(&traces.columns) {
            dst.copy_from_slice(&col[i].to_le_bytes());
        }
    }
    out
}

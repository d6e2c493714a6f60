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
    match try_header(rows, cols) {
        Ok(out) => out,
        Err(_) => {
            // as an infallible allocation would: the size of what could not be had
            let size = rows.saturating_mul(cols).saturating_mul(8);
            let layout = std::alloc::Layout::array::<u8>(size)
                .unwrap_or_else(|_| std::alloc::Layout::new::<[u8; 0]>());
            std::alloc::handle_alloc_error(layout)
        }
    }
}

/// [`header`], with an error instead of an abort when the memory for the data cannot be had.
fn try_header(rows: usize, cols: usize) -> Result<Vec<u8>, std::collections::TryReserveError> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + header length (2) = 10 bytes before the dict.
    let unpadded = 10 + dict.len() + 1; // +1 for the final newline
    let total = unpadded.div_ceil(64) * 64;
    let header_len = total - 10;
    let mut out = Vec::new();
    let data = rows.saturating_mul(cols).saturating_mul(8);
    out.try_reserve_exact(total.saturating_add(data))?;
    out.extend_from_slice(b"\x93NUMPY");
    out.push(1);
    out.push(0);
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    Ok(out)
}

/// The traces as a matrix with one row per sample: column 0 is t (ms), then one column per trace,
/// the same layout as traces.csv.
pub fn encode_traces(traces: &Traces) -> Vec<u8> {
    let mut out = header(traces.t.len(), traces.columns.len() + 1);
    fill_traces(&mut out, traces);
    out
}

/// [`encode_traces`], with an error instead of an abort when there is not memory enough for it.
pub fn try_encode_traces(traces: &Traces) -> std::io::Result<Vec<u8>> {
    let (rows, cols) = (traces.t.len(), traces.columns.len() + 1);
    let mut out = try_header(rows, cols).map_err(|_| {
        let size = super::limits::human_bytes(rows as u128 * cols as u128 * 8);
        std::io::Error::new(
            std::io::ErrorKind::OutOfMemory,
            format!("out of memory for traces.npy ({size})"),
        )
    })?;
    fill_traces(&mut out, traces);
    Ok(out)
}

/// Appends the data of [`encode_traces`] to its header (whose capacity holds it).
fn fill_traces(out: &mut Vec<u8>, traces: &Traces) {
    let rows = traces.t.len();
    let cols = traces.columns.len() + 1;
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
}

//! Shards of a run (`--shard K/N`) and what `drillstring merge` needs from them: the shard
//! manifest `shard.json` (written last; what the shard is part of and whether it finished), the
//! identity of a case (a hash of its resolved text), and the binary encoding of per-sample
//! results.
//!
//! A leaf of the binary: the commands that shard (mc, map, sweep) and `merge` use it, it uses
//! none of them. Nothing here knows about Slurm: a shard is K and N, however it is started.

use crate::input::BadInput;
use anyhow::{Context, Result};
use drillstring::ensemble::{EnsembleSketch, SampleResult, SampleStatus, Trace};
use drillstring::exact::DecodeError;
use drillstring::step_size::StepChoice;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

/// The manifest every shard folder holds.
pub const MANIFEST: &str = "shard.json";

/// Shard K of N (K 0-based, so a Slurm array's `$SLURM_ARRAY_TASK_ID` can be passed as it is).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    /// K.
    pub index: u64,
    /// N.
    pub count: u64,
}

/// Parses `K/N` for clap.
pub fn parse_spec(text: &str) -> Result<ShardSpec, String> {
    let err = || format!("\"{text}\": expected K/N with 0 ≤ K < N, e.g. 3/8 (K is 0-based)");
    let (k, n) = text.split_once('/').ok_or_else(err)?;
    let index: u64 = k.trim().parse().map_err(|_| err())?;
    let count: u64 = n.trim().parse().map_err(|_| err())?;
    if count == 0 || index >= count {
        return Err(err());
    }
    Ok(ShardSpec { index, count })
}

/// What `shard.json` records.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// "complete" once every file of the shard is written.
    pub status: String,
    /// The command that ran: "mc", "map" or "sweep".
    pub command: String,
    /// drillstring's version.
    pub version: String,
    /// FNV-1a hash of the resolved case text (see [`case_hash`]).
    pub case_hash: String,
    /// Seed of the samples.
    pub seed: u64,
    /// Items of the whole run: samples (mc) or points (map, sweep).
    pub items: u64,
    /// K.
    pub shard: u64,
    /// N.
    pub shards: u64,
    /// The items of this shard, [start, end).
    pub range: (u64, u64),
    /// Processes (mc), in order.
    pub processes: Vec<String>,
    /// Sketch capacity when envelope quantiles are sketched; null when traces are kept.
    pub envelope_sketch: Option<usize>,
    /// `mc --tolerance` (percentage points of the mean S_ss), which sets every shard's Δ; null
    /// without one.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Whether the shards split the samples of every point of a study (`map --shard-samples`)
    /// rather than its points; `items` and `range` are then samples.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub samples_split: bool,
    /// The command's arguments without `--shard`, `--shard-samples`, `--out` and `--force` (map
    /// and sweep merge by running them again over the shards' finished points).
    pub args: Vec<String>,
}

/// Reads `DIR/shard.json`; a folder without one is not a shard (bad input naming it).
pub fn read_manifest(dir: &Path) -> Result<Manifest> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        BadInput(format!(
            "{}: not a shard folder (cannot read {MANIFEST}: {e})",
            dir.display()
        ))
    })?;
    serde_json::from_str(&text)
        .map_err(|e| BadInput(format!("{}: unreadable {MANIFEST}: {e}", path.display())).into())
}

/// A stable 64-bit FNV-1a hash, in hex, of the text of a resolved case: shards of one run have
/// the same one.
pub fn case_hash(text: &str) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in text.bytes() {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// The command line as typed, without `--shard`, `--shard-samples`, `--out`, `--force` and
/// their values.
pub fn args_without_placement() -> Vec<String> {
    let mut out = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--shard" | "--out" => {
                args.next();
            }
            "--force" | "--shard-samples" => {}
            _ if a.starts_with("--shard=") || a.starts_with("--out=") => {}
            _ => out.push(a),
        }
    }
    out
}

/// Appends one sample (with its trace, which may be empty) to `out`.
pub fn encode_sample(sample: &SampleResult, out: &mut Vec<u8>) {
    out.extend_from_slice(&sample.index.to_le_bytes());
    match &sample.status {
        SampleStatus::Completed => out.push(0),
        SampleStatus::Failed { time, reason } => {
            out.push(1);
            out.extend_from_slice(&time.to_bits().to_le_bytes());
            out.extend_from_slice(&(reason.len() as u64).to_le_bytes());
            out.extend_from_slice(reason.as_bytes());
        }
    }
    for v in [
        sample.stick_slip_severity_pct,
        sample.min_bit_speed,
        sample.max_bit_speed,
        sample.min_bit_axial_speed,
        sample.bit_speed_energy,
        sample.top_speed_fluctuation_pct,
        sample.min_top_torque,
        sample.max_top_torque,
        sample.initial_process_value,
    ] {
        out.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    let t = &sample.trace;
    for signal in [
        &t.bit_speed,
        &t.bit_axial_speed,
        &t.torque_on_bit,
        &t.cutting_coefficient,
    ] {
        out.extend_from_slice(&(signal.len() as u64).to_le_bytes());
        for v in signal {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

fn take<'a>(bytes: &mut &'a [u8], n: usize) -> Result<&'a [u8], DecodeError> {
    if bytes.len() < n {
        return Err(DecodeError::Truncated {
            needed: n,
            available: bytes.len(),
        });
    }
    let (head, tail) = bytes.split_at(n);
    *bytes = tail;
    Ok(head)
}

/// Reads a little-endian u64.
pub fn take_u64(bytes: &mut &[u8]) -> Result<u64, DecodeError> {
    let mut b = [0u8; 8];
    b.copy_from_slice(take(bytes, 8)?);
    Ok(u64::from_le_bytes(b))
}

/// Reads a little-endian f64.
pub fn take_f64(bytes: &mut &[u8]) -> Result<f64, DecodeError> {
    take_u64(bytes).map(f64::from_bits)
}

/// Reads a length that must fit in what is left (each element `size` bytes).
fn take_len(bytes: &mut &[u8], size: usize) -> Result<usize, DecodeError> {
    let len = take_u64(bytes)?;
    if len > (bytes.len() / size) as u64 {
        return Err(DecodeError::Invalid {
            field: "length",
            value: len,
        });
    }
    Ok(len as usize)
}

/// Reads a sample written by [`encode_sample`] off the front of `bytes`.
pub fn decode_sample(bytes: &mut &[u8]) -> Result<SampleResult, DecodeError> {
    let index = take_u64(bytes)?;
    let status = match take(bytes, 1)?[0] {
        0 => SampleStatus::Completed,
        1 => {
            let time = take_f64(bytes)?;
            let len = take_len(bytes, 1)?;
            let reason = String::from_utf8_lossy(take(bytes, len)?).into_owned();
            SampleStatus::Failed { time, reason }
        }
        other => {
            return Err(DecodeError::Invalid {
                field: "sample status",
                value: u64::from(other),
            });
        }
    };
    let mut scalars = [0.0; 9];
    for v in &mut scalars {
        *v = take_f64(bytes)?;
    }
    let mut signal = || -> Result<Vec<f32>, DecodeError> {
        let len = take_len(bytes, 4)?;
        Ok(take(bytes, 4 * len)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    };
    let trace = Trace {
        bit_speed: signal()?,
        bit_axial_speed: signal()?,
        torque_on_bit: signal()?,
        cutting_coefficient: signal()?,
    };
    // A run records the four signals together; the statistics index them by the first's length.
    let len = trace.bit_speed.len();
    for other in [
        &trace.bit_axial_speed,
        &trace.torque_on_bit,
        &trace.cutting_coefficient,
    ] {
        if other.len() != len {
            return Err(DecodeError::Invalid {
                field: "trace length (the four signals of a sample differ)",
                value: other.len() as u64,
            });
        }
    }
    let [
        severity,
        min_w,
        max_w,
        min_u,
        energy,
        top_fluctuation,
        min_top_torque,
        max_top_torque,
        h0,
    ] = scalars;
    Ok(SampleResult {
        index,
        status,
        stick_slip_severity_pct: severity,
        min_bit_speed: min_w,
        max_bit_speed: max_w,
        min_bit_axial_speed: min_u,
        bit_speed_energy: energy,
        top_speed_fluctuation_pct: top_fluctuation,
        min_top_torque,
        max_top_torque,
        initial_process_value: h0,
        trace,
    })
}

/// One piece of a process's ensemble: the samples of `range` and what every piece shares (the
/// output times and the deterministic continuation), with the time it took.
#[derive(Debug, Clone)]
pub struct Part {
    /// Samples run, [start, end).
    pub range: std::ops::Range<u64>,
    /// The samples kept in memory (in index order).
    pub samples: Vec<SampleResult>,
    /// The streamed envelopes (`--envelope-sketch`).
    pub sketch: Option<EnsembleSketch>,
    /// Output times of the traces, s.
    pub time: Vec<f64>,
    /// Deterministic continuation's bit speed at `time`, rad/s.
    pub deterministic_bit_speed: Vec<f64>,
    /// Its S_ss, %.
    pub deterministic_severity_pct: f64,
    /// Stochastic window, s.
    pub window_s: (f64, f64),
    /// Steps per sample at the case's Δ.
    pub steps: u64,
    /// The Δ chosen for `mc --tolerance` (without its pilot samples, which are among
    /// `samples` when in `range`); every shard of a run chooses the same.
    pub step_choice: Option<StepChoice>,
    /// Wall time of the piece, s.
    pub wall_time_s: f64,
    /// Wall time of its sample loop, s.
    pub sample_loop_wall_time_s: f64,
}

/// Marks a part file (and its layout's version).
const PART_MAGIC: &[u8; 8] = b"DSPART03";
const SAMPLE_RECORD: u8 = 1;
const TRAILER_RECORD: u8 = 2;

/// Writes a part file as its samples come: one length-prefixed record per sample, then a
/// trailer with everything else of the [`Part`].
pub struct PartWriter {
    file: BufWriter<std::fs::File>,
    buffer: Vec<u8>,
}

impl PartWriter {
    /// Creates the file.
    pub fn create(path: &Path) -> Result<PartWriter> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let mut file = BufWriter::new(file);
        file.write_all(PART_MAGIC)?;
        Ok(PartWriter {
            file,
            buffer: Vec::new(),
        })
    }

    fn record(&mut self, kind: u8) -> Result<()> {
        self.file.write_all(&[kind])?;
        self.file
            .write_all(&(self.buffer.len() as u64).to_le_bytes())?;
        self.file.write_all(&self.buffer)?;
        self.buffer.clear();
        Ok(())
    }

    /// Appends a sample.
    pub fn sample(&mut self, sample: &SampleResult) -> Result<()> {
        encode_sample(sample, &mut self.buffer);
        self.record(SAMPLE_RECORD)
    }

    /// Writes the trailer (everything of `part` but its samples) and closes the file.
    pub fn finish(mut self, part: &Part) -> Result<()> {
        let b = &mut self.buffer;
        for v in [part.range.start, part.range.end, part.steps] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            part.deterministic_severity_pct,
            part.window_s.0,
            part.window_s.1,
            part.wall_time_s,
            part.sample_loop_wall_time_s,
        ] {
            b.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        for values in [&part.time, &part.deterministic_bit_speed] {
            b.extend_from_slice(&(values.len() as u64).to_le_bytes());
            for v in values {
                b.extend_from_slice(&v.to_bits().to_le_bytes());
            }
        }
        match &part.sketch {
            Some(sketch) => {
                b.push(1);
                sketch.encode(b);
            }
            None => b.push(0),
        }
        // The step choice as JSON (empty without one): only `merge` reads it, into summary.json.
        let choice = match &part.step_choice {
            Some(c) => serde_json::to_vec(c)?,
            None => Vec::new(),
        };
        b.extend_from_slice(&(choice.len() as u64).to_le_bytes());
        b.extend_from_slice(&choice);
        self.record(TRAILER_RECORD)?;
        self.file.flush()?;
        Ok(())
    }
}

/// Reads a part file; `each` sees every sample as it is read (to drop traces the caller does
/// not need) and says whether to keep it.
pub fn read_part(path: &Path, each: &mut dyn FnMut(&mut SampleResult) -> bool) -> Result<Part> {
    let shown = path.display();
    let corrupt = |e: DecodeError| BadInput(format!("{shown}: corrupt part file: {e}"));
    let file = std::fs::File::open(path).map_err(|e| BadInput(format!("{shown}: {e}")))?;
    let mut file = BufReader::new(file);
    let mut magic = [0u8; 8];
    file.read_exact(&mut magic)
        .map_err(|e| BadInput(format!("{shown}: {e}")))?;
    if &magic != PART_MAGIC {
        return Err(BadInput(format!("{shown}: not a drillstring part file")).into());
    }
    // A record cannot be longer than the file: an untrusted length is checked before the
    // buffer is sized for it.
    let file_len = file
        .get_ref()
        .metadata()
        .map_err(|e| BadInput(format!("{shown}: {e}")))?
        .len();
    let mut samples = Vec::new();
    let mut buffer = Vec::new();
    loop {
        let mut head = [0u8; 9];
        file.read_exact(&mut head).map_err(|_| {
            BadInput(format!(
                "{shown}: ends before its trailer (an unfinished shard)"
            ))
        })?;
        let len = u64::from_le_bytes(head[1..].try_into().unwrap_or([0; 8]));
        if len > file_len {
            return Err(BadInput(format!(
                "{shown}: corrupt part file: a record of {len} bytes in a file of {file_len}"
            ))
            .into());
        }
        buffer.resize(len as usize, 0);
        file.read_exact(&mut buffer)
            .map_err(|_| BadInput(format!("{shown}: truncated record")))?;
        let mut bytes = buffer.as_slice();
        match head[0] {
            SAMPLE_RECORD => {
                let mut sample = decode_sample(&mut bytes).map_err(corrupt)?;
                if each(&mut sample) {
                    samples.push(sample);
                }
            }
            TRAILER_RECORD => {
                let b = &mut bytes;
                let (start, end, steps) = (
                    take_u64(b).map_err(corrupt)?,
                    take_u64(b).map_err(corrupt)?,
                    take_u64(b).map_err(corrupt)?,
                );
                let mut scalars = [0.0; 5];
                for v in &mut scalars {
                    *v = take_f64(b).map_err(corrupt)?;
                }
                let mut vector = || -> Result<Vec<f64>, DecodeError> {
                    let len = take_len(b, 8)?;
                    (0..len).map(|_| take_f64(b)).collect()
                };
                let time = vector().map_err(corrupt)?;
                let deterministic_bit_speed = vector().map_err(corrupt)?;
                let sketch = match take(b, 1).map_err(corrupt)?[0] {
                    0 => None,
                    _ => Some(EnsembleSketch::decode(b).map_err(corrupt)?),
                };
                let len = take_len(b, 1).map_err(corrupt)?;
                let choice = take(b, len).map_err(corrupt)?;
                let step_choice = if choice.is_empty() {
                    None
                } else {
                    Some(
                        serde_json::from_slice(choice)
                            .map_err(|e| BadInput(format!("{shown}: corrupt step choice: {e}")))?,
                    )
                };
                let [det, w0, w1, wall, loop_wall] = scalars;
                return Ok(Part {
                    range: start..end,
                    samples,
                    sketch,
                    time,
                    deterministic_bit_speed,
                    deterministic_severity_pct: det,
                    window_s: (w0, w1),
                    steps,
                    step_choice,
                    wall_time_s: wall,
                    sample_loop_wall_time_s: loop_wall,
                });
            }
            other => {
                return Err(BadInput(format!("{shown}: unknown record kind {other}")).into());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_specs_are_k_of_n_zero_based() {
        assert_eq!(parse_spec("3/8"), Ok(ShardSpec { index: 3, count: 8 }));
        assert_eq!(parse_spec("0/1"), Ok(ShardSpec { index: 0, count: 1 }));
        for bad in ["8/8", "1/0", "3", "a/b", "-1/4", ""] {
            assert!(parse_spec(bad).is_err(), "{bad}");
        }
        assert!(parse_spec("4/4").unwrap_err().contains("0 ≤ K < N"));
    }

    #[test]
    fn samples_read_back_bit_for_bit() {
        let sample = SampleResult {
            index: 7,
            status: SampleStatus::Failed {
                time: 12.5,
                reason: "Newton failed".into(),
            },
            stick_slip_severity_pct: 101.25,
            min_bit_speed: -0.0,
            max_bit_speed: f64::NAN,
            min_bit_axial_speed: 1e-300,
            bit_speed_energy: 3.0,
            top_speed_fluctuation_pct: 4.5,
            min_top_torque: -2.0e3,
            max_top_torque: 6.0e3,
            initial_process_value: -0.1,
            trace: Trace {
                bit_speed: vec![1.0, 2.5],
                bit_axial_speed: vec![0.0, -0.0],
                torque_on_bit: vec![f32::MIN_POSITIVE, 3.0],
                cutting_coefficient: vec![9.5e6, 1.0],
            },
        };
        let mut bytes = Vec::new();
        encode_sample(&sample, &mut bytes);
        let back = decode_sample(&mut bytes.as_slice()).unwrap();
        assert_eq!(back.max_bit_speed.to_bits(), f64::NAN.to_bits());
        assert!(back.min_bit_speed.is_sign_negative());
        assert_eq!(
            SampleResult {
                max_bit_speed: 0.0,
                ..back
            },
            SampleResult {
                max_bit_speed: 0.0,
                ..sample.clone()
            }
        );
        assert!(decode_sample(&mut &bytes[..bytes.len() - 2]).is_err());
        assert_eq!(case_hash("a"), "af63dc4c8601ec8c");
        // The four signals of a sample have one length: a record where they differ is corrupt
        // (the statistics would index past the shorter ones).
        let mut uneven = sample.clone();
        uneven.trace.bit_axial_speed.pop();
        let mut bytes = Vec::new();
        encode_sample(&uneven, &mut bytes);
        let err = decode_sample(&mut bytes.as_slice()).unwrap_err();
        assert!(err.to_string().contains("trace length"), "{err}");
    }

    #[test]
    fn a_record_longer_than_its_file_is_bad_input_not_an_allocation() {
        let dir = std::env::temp_dir().join(format!("drillstring-part-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("part-ou.bin");
        let mut bytes = PART_MAGIC.to_vec();
        bytes.push(SAMPLE_RECORD);
        bytes.extend_from_slice(&u64::MAX.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = read_part(&path, &mut |_| true).unwrap_err();
        assert!(crate::input::is_bad_input(&err), "{err}");
        assert!(err.to_string().contains("corrupt part file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

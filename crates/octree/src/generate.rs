//! Synthetic volumes, streamed slice by slice.
//!
//! A [`Generator`] computes each z-slice on demand, for any dims and dtype, so volumes of
//! 1024^3 or 2048^3 are produced without holding them in memory. Values are in `[0, 1]` and
//! are quantised as: u8 `round(255 v)`, u16 `round(65535 v)`, i16 `round(65535 v) - 32768`
//! (the full signed range -32768..32767), i8 `round(255 v) - 128`, u32 `round(2^32-1 v)`,
//! i32 `round((2^32-1) v) - 2^31`, f32 and f64 `v` unchanged; rounding is to nearest, ties to
//! even (as numpy's `rint`, so the u8 Marschner–Lobb volume matches the peer harness's
//! `gen_volumes.py` byte for byte).

use crate::input::{SliceSource, VolumeInfo};
use crate::store::AtomicOutput;
use crate::{DType, Error, Result};
use std::f64::consts::PI;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Which synthetic field to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Synthetic {
    /// The Marschner–Lobb reconstruction test signal (f_M = 6, alpha = 0.25) on [-1, 1]^3.
    MarschnerLobb,
    /// A thin spherical shell (value 1) in an empty box (value 0): the sparse scene.
    Shell,
    /// Smooth multi-octave value noise.
    Noise,
}

impl Synthetic {
    /// Parses `ml`/`marschner-lobb`, `shell` or `noise`.
    pub fn parse(s: &str) -> Option<Synthetic> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ml" | "marschner-lobb" | "marschnerlobb" => Some(Synthetic::MarschnerLobb),
            "shell" => Some(Synthetic::Shell),
            "noise" => Some(Synthetic::Noise),
            _ => None,
        }
    }

    /// The short name (`ml`, `shell`, `noise`).
    pub fn name(self) -> &'static str {
        match self {
            Synthetic::MarschnerLobb => "ml",
            Synthetic::Shell => "shell",
            Synthetic::Noise => "noise",
        }
    }
}

/// Marschner–Lobb frequency f_M (Marschner & Lobb 1994).
const ML_FM: f64 = 6.0;
/// Marschner–Lobb alpha.
const ML_ALPHA: f64 = 0.25;
/// Shell radius as a fraction of the smallest box extent (0.3 keeps most 8^3 leaves of a
/// 64^3 volume empty).
const SHELL_RADIUS: f64 = 0.3;
/// Shell thickness (value 1) as a fraction of the smallest box extent.
const SHELL_THICKNESS: f64 = 0.02;
/// Width, in samples, over which the shell falls from 1 to 0 on each side.
const SHELL_FALLOFF: f64 = 2.0;
/// Noise octaves.
const NOISE_OCTAVES: u32 = 4;
/// Lattice cells across the volume in the coarsest noise octave.
const NOISE_BASE_CELLS: f64 = 4.0;
/// Narrowest lattice cell, in samples, of any noise octave but the first.
const NOISE_MIN_CELL: f64 = 4.0;

/// A synthetic volume as a [`SliceSource`], computing each slice when it is read.
pub struct Generator {
    kind: Synthetic,
    info: VolumeInfo,
    seed: u64,
    z: usize,
    /// Vertex coordinates per axis: for Marschner–Lobb the [-1, 1] grid, otherwise unused.
    coords: [Vec<f64>; 3],
    /// Marschner–Lobb only: `alpha (1 + rho_r(r))` per (i, j), which does not depend on z.
    ml_radial: Vec<f64>,
    values: Vec<f64>,
}

impl Generator {
    /// A generator of `kind` with `dims` vertices and samples of `dtype` (noise seed 1).
    pub fn new(kind: Synthetic, dims: [usize; 3], dtype: DType) -> Result<Generator> {
        let info = VolumeInfo {
            path: PathBuf::from(format!("synthetic:{}", kind.name())),
            dims,
            dtype,
            axes: crate::Axes::default(),
        };
        info.check_dims()?;
        let [nx, ny, nz] = dims;
        // The coordinate tables, the radial table (Marschner-Lobb) and one slice of values,
        // all f64, plus the slice bytes its reader fills: refused up front if too large.
        let plane = nx as u64 * ny as u64;
        let tables = (nx as u64 + ny as u64 + nz as u64)
            .saturating_add(if kind == Synthetic::MarschnerLobb {
                plane
            } else {
                0
            })
            .saturating_add(plane)
            .saturating_mul(8)
            .saturating_add(plane.saturating_mul(dtype.size() as u64));
        crate::memory::check_fits(&info.path, "the generator", tables)?;
        // Vertex i sits at x = -1 + i * 2/(n-1), the last one at exactly 1: numpy's
        // linspace(-1, 1, n), which gen_volumes.py uses.
        let coords: [Vec<f64>; 3] = dims.map(|n| {
            let step = 2.0 / (n - 1) as f64;
            (0..n)
                .map(|i| {
                    if i == n - 1 {
                        1.0
                    } else {
                        i as f64 * step - 1.0
                    }
                })
                .collect()
        });
        let ml_radial = if kind == Synthetic::MarschnerLobb {
            let mut t = Vec::with_capacity(nx.checked_mul(ny).unwrap_or(0));
            for &y in &coords[1] {
                for &x in &coords[0] {
                    t.push(ML_ALPHA * (1.0 + ml_rho_r((x * x + y * y).sqrt())));
                }
            }
            t
        } else {
            Vec::new()
        };
        Ok(Generator {
            kind,
            info,
            seed: 1,
            z: 0,
            coords,
            ml_radial,
            values: Vec::new(),
        })
    }

    /// The same generator with noise seed `seed` (only Noise uses it).
    pub fn with_seed(mut self, seed: u64) -> Generator {
        self.seed = seed;
        self
    }

    /// The field value in [0, 1] at vertex (i, j, k).
    pub fn value(&self, i: usize, j: usize, k: usize) -> f64 {
        match self.kind {
            Synthetic::MarschnerLobb => {
                ml_combine(self.ml_radial[i + self.info.dims[0] * j], self.coords[2][k])
            }
            Synthetic::Shell => shell_value(self.info.dims, [i, j, k]),
            Synthetic::Noise => noise_value(self.seed, self.info.dims, [i, j, k]),
        }
    }
}

/// rho_r(r) = cos(2 pi f_M cos(pi r / 2)), in the operation order of gen_volumes.py.
fn ml_rho_r(r: f64) -> f64 {
    (2.0 * PI * ML_FM * (PI * r / 2.0).cos()).cos()
}

/// Marschner & Lobb (1994), "An evaluation of reconstruction filters for volume rendering",
/// eq. for the test signal: rho(x, y, z) = (1 - sin(pi z / 2) + alpha (1 + rho_r(sqrt(x^2 +
/// y^2)))) / (2 (1 + alpha)), with `radial` = alpha (1 + rho_r).
fn ml_combine(radial: f64, z: f64) -> f64 {
    (1.0 - (PI * z / 2.0).sin() + radial) / (2.0 * (1.0 + ML_ALPHA))
}

/// The shell: 1 within half the thickness of radius R around the box centre (in vertex
/// units), falling to 0 over [`SHELL_FALLOFF`] samples with smoothstep 1 - (3t^2 - 2t^3),
/// exactly 0 beyond.
fn shell_value(dims: [usize; 3], v: [usize; 3]) -> f64 {
    let extent = dims
        .iter()
        .map(|&n| (n - 1) as f64)
        .fold(f64::INFINITY, f64::min);
    let r = (0..3)
        .map(|a| v[a] as f64 - (dims[a] - 1) as f64 / 2.0)
        .map(|d| d * d)
        .sum::<f64>()
        .sqrt();
    let dist = (r - SHELL_RADIUS * extent).abs() - SHELL_THICKNESS * extent / 2.0;
    if dist <= 0.0 {
        return 1.0;
    }
    let t = dist / SHELL_FALLOFF;
    if t >= 1.0 {
        0.0
    } else {
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

/// A hash of a lattice point to [0, 1) (splitmix64 finaliser over the packed coordinates).
fn lattice(seed: u64, octave: u32, p: [i64; 3]) -> f64 {
    let mut h = seed ^ (octave as u64).wrapping_mul(0xA24B_AED4_963E_E407);
    for c in p {
        h = (h ^ c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        h ^= h >> 31;
    }
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Value noise: per octave, the lattice values at the 8 corners of the point's lattice cell
/// interpolated with the quintic fade 6t^5 - 15t^4 + 10t^3 (Perlin 2002); octave o has
/// `NOISE_BASE_CELLS * 2^o` cells across the volume and weight 2^-o, normalised to [0, 1].
/// Octaves whose cells would be narrower than [`NOISE_MIN_CELL`] samples on the shortest
/// axis are left out, so the field stays smooth on small grids.
fn noise_value(seed: u64, dims: [usize; 3], v: [usize; 3]) -> f64 {
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let extent = dims
        .iter()
        .map(|&n| (n - 1) as f64)
        .fold(f64::INFINITY, f64::min);
    let (mut sum, mut weight) = (0.0, 0.0);
    for o in 0..NOISE_OCTAVES {
        let cells = NOISE_BASE_CELLS * f64::from(1u32 << o);
        if o > 0 && extent / cells < NOISE_MIN_CELL {
            break;
        }
        let u: [f64; 3] = std::array::from_fn(|a| v[a] as f64 / (dims[a] - 1) as f64 * cells);
        let base = u.map(|x| x.floor() as i64);
        let f: [f64; 3] = std::array::from_fn(|a| fade(u[a] - base[a] as f64));
        let mut acc = 0.0;
        for c in 0..8usize {
            let corner: [i64; 3] = std::array::from_fn(|a| base[a] + ((c >> a) & 1) as i64);
            let w: f64 = (0..3)
                .map(|a| if (c >> a) & 1 == 1 { f[a] } else { 1.0 - f[a] })
                .product();
            acc += w * lattice(seed, o, corner);
        }
        let amp = 0.5f64.powi(o as i32);
        sum += amp * acc;
        weight += amp;
    }
    (sum / weight).clamp(0.0, 1.0)
}

impl SliceSource for Generator {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<()> {
        let [nx, ny, nz] = self.info.dims;
        if self.z >= nz {
            return Err(Error::new(
                &self.info.path,
                format!("read past the last slice ({nz})"),
            ));
        }
        if buf.len() != self.info.slice_bytes() {
            return Err(Error::new(
                &self.info.path,
                "slice buffer has the wrong size",
            ));
        }
        let k = self.z;
        let mut values = std::mem::take(&mut self.values);
        values.clear();
        match self.kind {
            Synthetic::MarschnerLobb => {
                let z = self.coords[2][k];
                values.extend(self.ml_radial.iter().map(|&r| ml_combine(r, z)));
            }
            _ => {
                for j in 0..ny {
                    values.extend((0..nx).map(|i| self.value(i, j, k)));
                }
            }
        }
        quantise(self.info.dtype, &values, buf);
        self.values = values;
        self.z += 1;
        Ok(())
    }
}

/// Writes values in [0, 1] into `buf` as little-endian samples of `dtype` (module doc).
fn quantise(dtype: DType, values: &[f64], buf: &mut [u8]) {
    match dtype {
        DType::U8 => {
            for (b, &v) in buf.iter_mut().zip(values) {
                *b = (255.0 * v).round_ties_even().clamp(0.0, 255.0) as u8;
            }
        }
        DType::U16 => {
            for (b, &v) in buf.chunks_exact_mut(2).zip(values) {
                let q = (65535.0 * v).round_ties_even().clamp(0.0, 65535.0) as u16;
                b.copy_from_slice(&q.to_le_bytes());
            }
        }
        DType::I16 => {
            for (b, &v) in buf.chunks_exact_mut(2).zip(values) {
                let q = ((65535.0 * v).round_ties_even().clamp(0.0, 65535.0) - 32768.0) as i16;
                b.copy_from_slice(&q.to_le_bytes());
            }
        }
        DType::F32 => {
            for (b, &v) in buf.chunks_exact_mut(4).zip(values) {
                b.copy_from_slice(&(v as f32).to_le_bytes());
            }
        }
        DType::I8 => {
            for (b, &v) in buf.iter_mut().zip(values) {
                *b = ((255.0 * v).round_ties_even().clamp(0.0, 255.0) - 128.0) as i8 as u8;
            }
        }
        DType::U32 => {
            let top = u32::MAX as f64;
            for (b, &v) in buf.chunks_exact_mut(4).zip(values) {
                let q = (top * v).round_ties_even().clamp(0.0, top) as u32;
                b.copy_from_slice(&q.to_le_bytes());
            }
        }
        DType::I32 => {
            let top = u32::MAX as f64;
            for (b, &v) in buf.chunks_exact_mut(4).zip(values) {
                let q = ((top * v).round_ties_even().clamp(0.0, top) - 2_147_483_648.0) as i32;
                b.copy_from_slice(&q.to_le_bytes());
            }
        }
        DType::F64 => {
            for (b, &v) in buf.chunks_exact_mut(8).zip(values) {
                b.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Streams every slice of `source` to a headerless raw file at `path` (x fastest,
/// little-endian), atomically: on error no file remains. Returns the bytes written.
pub fn write_raw(source: &mut dyn SliceSource, path: &Path) -> Result<u64> {
    let info = source.info().clone();
    crate::store::remove_stale_temps(path);
    let out = AtomicOutput::create(path)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, out.file());
    let mut slice = crate::memory::zeroed(&info.path, "one z-slice", info.slice_bytes())?;
    for _ in 0..info.dims[2] {
        source.read_slice(&mut slice)?;
        w.write_all(&slice)
            .map_err(|e| Error::io(path, "writing raw volume", e))?;
    }
    w.flush()
        .map_err(|e| Error::io(path, "writing raw volume", e))?;
    drop(w);
    out.commit()?;
    Ok((info.slice_bytes() * info.dims[2]) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::Layout;
    use crate::store::{write, OpenOptions, Store, WriteOptions};

    const ML64_U8_XXH3: u64 = 0xe632_9ce9_3d04_3293;

    fn volume(g: &mut Generator) -> Vec<u8> {
        let mut out = vec![0u8; g.info().slice_bytes() * g.info().dims[2]];
        for s in out.chunks_exact_mut(g.info().slice_bytes()) {
            g.read_slice(s).unwrap();
        }
        out
    }

    #[test]
    fn marschner_lobb_matches_the_closed_form() {
        let n = 41;
        let mut g = Generator::new(Synthetic::MarschnerLobb, [n, n, n], DType::F32).unwrap();
        let data = volume(&mut g);
        // rho written out independently of the code above (Marschner & Lobb 1994).
        let rho = |x: f64, y: f64, z: f64| {
            let r = (x * x + y * y).sqrt();
            let rr = (2.0 * PI * 6.0 * (PI * r / 2.0).cos()).cos();
            (1.0 - (PI * z / 2.0).sin() + 0.25 * (1.0 + rr)) / 2.5
        };
        for (i, j, k) in [
            (0, 0, 0),
            (20, 20, 20),
            (40, 3, 17),
            (7, 40, 40),
            (13, 29, 2),
        ] {
            let c = |v: usize| -1.0 + 2.0 * v as f64 / (n - 1) as f64;
            let at = 4 * (i + n * (j + n * k));
            let got = f32::from_le_bytes(data[at..at + 4].try_into().unwrap());
            assert!(
                (got as f64 - rho(c(i), c(j), c(k))).abs() < 1e-6,
                "({i},{j},{k})"
            );
        }
        // At the centre r = 0, z = 0: rho = (1 + 0.25 (1 + cos(12 pi))) / 2.5 = 0.6.
        assert!((g.value(20, 20, 20) - 0.6).abs() < 1e-12);
        // u8 quantisation rounds 255 * rho.
        let mut g8 = Generator::new(Synthetic::MarschnerLobb, [n, n, n], DType::U8).unwrap();
        let d8 = volume(&mut g8);
        assert_eq!(d8[20 + n * (20 + n * 20)], 153);
    }

    /// Compares the u8 Marschner–Lobb volumes against files made by the peer harness's
    /// `gen_volumes.py OUTDIR --ml 64,65,128` (needs numpy, so opt-in: set
    /// PRZSWEEP_ML_REF_DIR=OUTDIR and run with --ignored).
    #[test]
    #[ignore]
    fn marschner_lobb_u8_equals_gen_volumes_py() {
        let dir = PathBuf::from(std::env::var("PRZSWEEP_ML_REF_DIR").expect("PRZSWEEP_ML_REF_DIR"));
        for n in [64, 65, 128] {
            let want = std::fs::read(dir.join(format!("ml{n}_u8.raw"))).unwrap();
            eprintln!(
                "ml{n}_u8.raw xxh3_64 {:#018x}",
                xxhash_rust::xxh3::xxh3_64(&want)
            );
            let mut g = Generator::new(Synthetic::MarschnerLobb, [n, n, n], DType::U8).unwrap();
            let got = volume(&mut g);
            let diff = got.iter().zip(&want).filter(|(a, b)| a != b).count();
            assert_eq!((got.len(), diff), (want.len(), 0), "ml{n}");
        }
    }

    #[test]
    fn marschner_lobb_64_u8_hash_matches_gen_volumes_py() {
        // xxh3_64 of ml64_u8.raw as written by gen_volumes.py (numpy 2.4.6), the file the VTK
        // comparison renders.
        let mut g = Generator::new(Synthetic::MarschnerLobb, [64, 64, 64], DType::U8).unwrap();
        assert_eq!(xxhash_rust::xxh3::xxh3_64(&volume(&mut g)), ML64_U8_XXH3);
    }

    #[test]
    fn integer_dtypes_span_their_ranges() {
        let mut g = Generator::new(Synthetic::Shell, [33, 33, 33], DType::I16).unwrap();
        let d = volume(&mut g);
        let vals: Vec<i16> = d
            .chunks_exact(2)
            .map(|c| i16::from_le_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(*vals.iter().min().unwrap(), -32768);
        assert_eq!(*vals.iter().max().unwrap(), 32767);
        let mut g = Generator::new(Synthetic::Shell, [33, 33, 33], DType::U16).unwrap();
        let d = volume(&mut g);
        assert!(d
            .chunks_exact(2)
            .any(|c| u16::from_le_bytes([c[0], c[1]]) == 65535));
        // The shell is 0 outside and 1 on the shell: the wider types reach both ends.
        for (dtype, lo, hi) in [
            (DType::I8, -128.0, 127.0),
            (DType::U32, 0.0, u32::MAX as f64),
            (DType::I32, i32::MIN as f64, i32::MAX as f64),
            (DType::F64, 0.0, 1.0),
        ] {
            let mut g = Generator::new(Synthetic::Shell, [33, 33, 33], dtype).unwrap();
            let d = volume(&mut g);
            let vals: Vec<f64> = d
                .chunks_exact(dtype.size())
                .map(|c| dtype.decode_le_f64(c))
                .collect();
            let min = vals.iter().cloned().fold(f64::INFINITY, f64::min);
            let max = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!((min, max), (lo, hi), "{dtype}");
        }
    }

    #[test]
    fn shell_is_sparse() {
        let dir = tempfile::tempdir().unwrap();
        let mut g = Generator::new(Synthetic::Shell, [64, 64, 64], DType::U8).unwrap();
        let path = dir.path().join("shell.store");
        let opts = WriteOptions {
            leaf_size: 8,
            progress: false,
        };
        let s = write(&mut g, &path, &opts).unwrap();
        assert_eq!(s.leaves, 512);
        assert!(
            s.constant_leaves * 10 >= s.leaves * 6,
            "{} of {}",
            s.constant_leaves,
            s.leaves
        );
        assert_eq!(s.value_range, [0.0, 255.0]);
        let store = Store::open(&path, &OpenOptions::default()).unwrap();
        let lay = Layout::new([64, 64, 64], 8);
        // The corner leaf is empty, the leaf where the shell crosses the -x axis is not
        // (radius 0.3 * 63 = 18.9 around 31.5: x = 12.6, in leaf column 1).
        assert_eq!(store.leaf_range(lay.leaf_at([0, 0, 0])), (0.0, 0.0));
        assert_eq!(store.leaf_range(lay.leaf_at([1, 3, 3])).1, 255.0);
        assert_eq!(store.leaf_range(lay.leaf_at([3, 3, 3])), (0.0, 0.0));
    }

    #[test]
    fn noise_is_smooth_deterministic_and_in_range() {
        let dims = [64, 48, 40];
        let mut a = Generator::new(Synthetic::Noise, dims, DType::F32)
            .unwrap()
            .with_seed(7);
        let mut b = Generator::new(Synthetic::Noise, dims, DType::F32)
            .unwrap()
            .with_seed(7);
        let mut c = Generator::new(Synthetic::Noise, dims, DType::F32)
            .unwrap()
            .with_seed(8);
        let (va, vb, vc) = (volume(&mut a), volume(&mut b), volume(&mut c));
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        let f: Vec<f32> = va
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert!(f.iter().all(|v| (0.0..=1.0).contains(v)));
        let hi = f.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let spread = hi - f.iter().cloned().fold(f32::INFINITY, f32::min);
        assert!(spread > 0.3, "spread {spread}");
        // Neighbours along x differ on average by far less than the spread (white noise
        // would give about a third of it).
        let steps: Vec<f32> = f
            .windows(2)
            .enumerate()
            .filter(|(n, _)| (n + 1) % dims[0] != 0)
            .map(|(_, w)| (w[1] - w[0]).abs())
            .collect();
        let mean_step = steps.iter().sum::<f32>() / steps.len() as f32;
        assert!(
            mean_step < 0.05 * spread,
            "mean step {mean_step}, spread {spread}"
        );
    }

    #[test]
    fn parse_names_and_bad_dims() {
        assert_eq!(Synthetic::parse("ml"), Some(Synthetic::MarschnerLobb));
        assert_eq!(
            Synthetic::parse("Marschner-Lobb"),
            Some(Synthetic::MarschnerLobb)
        );
        assert_eq!(Synthetic::parse("shell"), Some(Synthetic::Shell));
        assert_eq!(Synthetic::parse("noise"), Some(Synthetic::Noise));
        assert_eq!(Synthetic::parse("sphere"), None);
        let err = Generator::new(Synthetic::Noise, [1, 8, 8], DType::U8)
            .err()
            .unwrap();
        assert!(
            err.to_string().starts_with("synthetic:noise: dims 1x8x8"),
            "{err}"
        );
    }

    #[test]
    fn write_raw_streams_every_slice() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ml.raw");
        let mut g = Generator::new(Synthetic::MarschnerLobb, [9, 8, 7], DType::U16).unwrap();
        assert_eq!(write_raw(&mut g, &path).unwrap(), 9 * 8 * 7 * 2);
        let mut again = Generator::new(Synthetic::MarschnerLobb, [9, 8, 7], DType::U16).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), volume(&mut again));
        // A source that runs dry half-way leaves nothing behind.
        let mut short = Generator::new(Synthetic::MarschnerLobb, [9, 8, 7], DType::U16).unwrap();
        let mut s = vec![0u8; short.info().slice_bytes()];
        short.read_slice(&mut s).unwrap();
        assert!(write_raw(&mut short, &dir.path().join("short.raw")).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}

//! Round-trip tests of the store: write from memory, open, compare every stored sample.

use super::*;
use crate::bricks::BrickSource;
use crate::input::{SliceSource, VolumeInfo};
use crate::{DType, Error};
use std::path::{Path, PathBuf};

/// A volume held in memory as little-endian bytes, served slice by slice; optionally fails
/// when asked for slice `fail_at`.
pub(super) struct MemSource {
    pub info: VolumeInfo,
    pub data: Vec<u8>,
    pub z: usize,
    pub fail_at: Option<usize>,
}

impl SliceSource for MemSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> crate::Result<()> {
        if Some(self.z) == self.fail_at {
            return Err(Error::new(&self.info.path, "injected failure"));
        }
        let n = self.info.slice_bytes();
        buf.copy_from_slice(&self.data[self.z * n..(self.z + 1) * n]);
        self.z += 1;
        Ok(())
    }
}

/// A test sample value at vertex index `n`: constant 7 in the first three z-slices (so some
/// leaves are constant), pseudo-random (and negative for i16/f32) elsewhere.
fn sample_value(n: usize, k: usize, dtype: DType) -> f64 {
    if k < 3 {
        return 7.0;
    }
    let h = (n as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .rotate_left(17)
        ^ 0x5555;
    let u = (h % 10_000) as f64 / 9_999.0;
    match dtype {
        DType::U8 => (u * 255.0).round(),
        DType::U16 => (u * 65_535.0).round(),
        DType::I16 => (u * 65_535.0).round() - 32_768.0,
        DType::F32 => u * 10.0 - 5.0,
        DType::I8 => (u * 255.0).round() - 128.0,
        DType::U32 => (u * 4_294_967_295.0).round(),
        DType::I32 => (u * 4_294_967_295.0).round() - 2_147_483_648.0,
        // Not representable in f32: the store keeps the f64 exactly.
        DType::F64 => u * 10.0 - 5.0 + 1e-12,
    }
}

/// Builds a source of `dims` and `dtype` with the values of [`sample_value`].
pub(super) fn mem_source(dims: [usize; 3], dtype: DType) -> MemSource {
    let mut data = Vec::new();
    for n in 0..dims.iter().product::<usize>() {
        let v = sample_value(n, n / (dims[0] * dims[1]), dtype);
        let mut bytes = [0u8; 8];
        dtype.encode_le(v, &mut bytes);
        data.extend_from_slice(&bytes[..dtype.size()]);
    }
    MemSource {
        info: VolumeInfo {
            path: PathBuf::from("mem.raw"),
            dims,
            dtype,
            axes: crate::Axes::diagonal([1.0, 0.5, 2.0]),
        },
        data,
        z: 0,
        fail_at: None,
    }
}

/// Writes a store of `src` with leaf size `leaf` into `dir` and returns its path.
pub(super) fn write_store(dir: &Path, src: &mut MemSource, leaf: usize) -> PathBuf {
    let path = dir.join(format!("v-{}-{leaf}.store", src.info.dtype));
    let opts = WriteOptions {
        leaf_size: leaf,
        progress: false,
    };
    write(src, &path, &opts).unwrap();
    path
}

/// Checks every stored sample, range and node of the store at `path` against `src`.
fn check_round_trip(path: &Path, src: &MemSource, leaf_size: usize) {
    let store = Store::open(path, &OpenOptions::default()).unwrap();
    let dims = src.info.dims;
    let dtype = src.info.dtype;
    let s = dtype.size();
    assert_eq!(store.info().dims, dims);
    assert_eq!(store.info().dtype, dtype);
    assert_eq!(store.info().axes, crate::Axes::diagonal([1.0, 0.5, 2.0]));
    assert_eq!(store.info().path, path);
    assert_eq!(store.layout().leaf_size(), leaf_size);
    let at = |i: usize, j: usize, k: usize| {
        let n = i + dims[0] * (j + dims[1] * k);
        dtype.decode_le(&src.data[n * s..])
    };
    let mut f32s = Vec::new();
    let mut constant = 0;
    for id in 0..store.leaf_count() {
        let leaf = *store.layout().leaf(id);
        let bytes = store.leaf_bytes(id).unwrap();
        let p = leaf.padded_dims();
        assert_eq!(bytes.len(), p.iter().product::<usize>() * s);
        store.read_leaf(id, &mut f32s).unwrap();
        assert_eq!(f32s.len(), leaf.padded_len());
        let mut want = (f32::INFINITY, f32::NEG_INFINITY);
        for pk in 0..p[2] {
            for pj in 0..p[1] {
                for pi in 0..p[0] {
                    // The stored vertex is the clamped volume vertex at cell_lo - 1 + p.
                    let v = [pi, pj, pk];
                    let idx: [usize; 3] = std::array::from_fn(|a| {
                        (leaf.cell_lo[a] as i64 + v[a] as i64 - 1).clamp(0, dims[a] as i64 - 1)
                            as usize
                    });
                    let expect = at(idx[0], idx[1], idx[2]);
                    let q = pi + p[0] * (pj + p[1] * pk);
                    assert_eq!(
                        dtype.decode_le(&bytes[q * s..]),
                        expect,
                        "leaf {id} padded {v:?}"
                    );
                    assert_eq!(f32s[q], expect);
                    let owned = (0..3).all(|a| v[a] >= 1 && v[a] + 1 < p[a]);
                    if owned {
                        want = (want.0.min(expect), want.1.max(expect));
                    }
                }
            }
        }
        assert_eq!(store.leaf_range(id), want, "leaf {id}");
        assert_eq!(store.is_constant(id), want.0 == want.1);
        constant += usize::from(want.0 == want.1);
    }
    // Node ranges against the vertices of each node's box, straight from the source.
    for (id, n) in store.layout().nodes().iter().enumerate() {
        let mut want = (f32::INFINITY, f32::NEG_INFINITY);
        for k in n.cell_lo[2]..=n.cell_hi[2] {
            for j in n.cell_lo[1]..=n.cell_hi[1] {
                for i in n.cell_lo[0]..=n.cell_hi[0] {
                    let v = at(i as usize, j as usize, k as usize);
                    want = (want.0.min(v), want.1.max(v));
                }
            }
        }
        assert_eq!(store.node_range(id), want, "node {id}");
    }
    let summary = store.summary();
    assert_eq!(summary.constant_leaves, constant);
    assert_eq!(
        summary.leaves,
        store.layout().grid().iter().product::<usize>()
    );
    assert_eq!(summary.file_bytes, std::fs::metadata(path).unwrap().len());
    assert_eq!(store.leaves_loaded(), 2 * store.leaf_count() as u64);
}

#[test]
fn round_trip_every_dtype_and_leaf_size() {
    let dir = tempfile::tempdir().unwrap();
    for dims in [[37, 50, 23], [2, 2, 2], [65, 3, 17]] {
        for leaf in [1, 4, 7, 8, 16, 32] {
            for dtype in DType::ALL {
                if leaf == 1 && dims == [37, 50, 23] && dtype != DType::U16 {
                    continue; // 38808 page-aligned leaves: one dtype is enough here
                }
                let mut src = mem_source(dims, dtype);
                let path = write_store(dir.path(), &mut src, leaf);
                check_round_trip(&path, &src, leaf);
                std::fs::remove_file(&path).unwrap();
            }
        }
    }
}

#[test]
fn deep_stacks_wrap_the_ring_of_planes_many_times() {
    // The writer's ring holds 2 L + 3 planes while one layer is packed and the next read:
    // stacks many rings deep, with a last layer shorter than the others, and nz one either
    // side of the ring size.
    let dir = tempfile::tempdir().unwrap();
    for (dims, leaf) in [
        ([5, 4, 61], 2),
        ([6, 3, 60], 3),
        ([4, 5, 59], 5),
        ([3, 3, 12], 5),
        ([3, 3, 14], 5),
        ([3, 3, 13], 5),
    ] {
        let mut src = mem_source(dims, DType::I16);
        let path = write_store(dir.path(), &mut src, leaf);
        check_round_trip(&path, &src, leaf);
        std::fs::remove_file(&path).unwrap();
    }
}

#[test]
fn write_returns_the_summary_info_reports() {
    let dir = tempfile::tempdir().unwrap();
    let mut src = mem_source([20, 9, 11], DType::I16);
    let path = dir.path().join("s.store");
    let written = write(&mut src, &path, &WriteOptions::default()).unwrap();
    let store = Store::open(&path, &OpenOptions::default()).unwrap();
    assert_eq!(written, store.summary());
    assert_eq!(written.leaf_size, DEFAULT_LEAF_SIZE);
    let json = serde_json::to_value(&written).unwrap();
    assert_eq!(json["dims"], serde_json::json!([20, 9, 11]));
    assert_eq!(json["dtype"], "i16");
}

#[test]
fn typed_views_are_zero_copy_and_check_the_dtype() {
    let dir = tempfile::tempdir().unwrap();
    let mut src = mem_source([30, 20, 10], DType::U16);
    let path = write_store(dir.path(), &mut src, 8);
    let store = Store::open(&path, &OpenOptions::default()).unwrap();
    let view = store.leaf_u16(3).unwrap();
    let bytes = store.leaf_bytes(3).unwrap();
    assert_eq!(view.as_ptr() as usize, bytes.as_ptr() as usize);
    assert_eq!(view.as_ptr() as usize % 4096, 0);
    assert_eq!(view[5], u16::from_le_bytes([bytes[10], bytes[11]]));
    let err = store.leaf_f32(3).unwrap_err();
    assert!(err.to_string().contains("not f32"), "{err}");
    assert!(store.leaf_u8(3).is_err() && store.leaf_i16(3).is_err());
    assert!(store.leaf_bytes(store.leaf_count()).is_err());
    // Hints on valid and invalid ids never fail or panic; data stays readable after release.
    store.will_need(3);
    store.release(3);
    store.release(usize::MAX);
    assert_eq!(store.leaf_u16(3).unwrap()[5], view[5]);
    assert_eq!(store.bytes_touched(), 3 * bytes.len() as u64);
}

#[test]
fn bad_write_arguments_name_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let mut src = mem_source([5, 5, 5], DType::U8);
    let opts = WriteOptions {
        leaf_size: 0,
        progress: false,
    };
    let err = write(&mut src, &dir.path().join("x.store"), &opts).unwrap_err();
    assert_eq!(err.path(), PathBuf::from("mem.raw"));
    let mut flat = mem_source([5, 5, 5], DType::U8);
    flat.info.dims = [5, 1, 25];
    let err = write(
        &mut flat,
        &dir.path().join("x.store"),
        &WriteOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().starts_with("mem.raw: dims 5x1x25"), "{err}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn failed_write_leaves_no_file_and_keeps_an_old_store() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.store");
    let mut src = mem_source([20, 20, 20], DType::F32);
    src.fail_at = Some(10);
    let err = write(&mut src, &path, &WriteOptions::default()).unwrap_err();
    assert_eq!(err.message(), "injected failure");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // A good store already there survives a failed rewrite untouched.
    let mut good = mem_source([20, 20, 20], DType::F32);
    write(&mut good, &path, &WriteOptions::default()).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut bad = mem_source([20, 20, 20], DType::F32);
    bad.fail_at = Some(19);
    assert!(write(&mut bad, &path, &WriteOptions::default()).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// A source that hands out the same slice over and over (to time the writer alone).
struct RepeatSource {
    info: VolumeInfo,
    slice: Vec<u8>,
}

impl SliceSource for RepeatSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> crate::Result<()> {
        buf.copy_from_slice(&self.slice);
        Ok(())
    }
}

/// Writer throughput on a PRZSWEEP_BENCH_N^3 u16 volume (default 256); opt-in, for
/// `cargo test --release -p przsweep-octree write_throughput -- --ignored --nocapture`.
#[test]
#[ignore]
fn write_throughput() {
    let n: usize = std::env::var("PRZSWEEP_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let dtype = DType::U16;
    let slice: Vec<u8> = (0..n * n * dtype.size())
        .map(|i| (i * 7 % 251) as u8)
        .collect();
    let mut src = RepeatSource {
        info: VolumeInfo {
            path: PathBuf::from("repeat"),
            dims: [n; 3],
            dtype,
            axes: crate::Axes::diagonal([1.0; 3]),
        },
        slice,
    };
    let dir =
        tempfile::tempdir_in(std::env::var("PRZSWEEP_BENCH_DIR").unwrap_or_else(|_| "/tmp".into()))
            .unwrap();
    let path = dir.path().join("bench.store");
    let t = std::time::Instant::now();
    let s = write(&mut src, &path, &WriteOptions::default()).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let mb = (n * n * n * dtype.size()) as f64 / 1e6;
    eprintln!(
        "{n}^3 u16: {mb:.0} MB in {secs:.2} s = {:.0} MB/s, file {} bytes",
        mb / secs,
        s.file_bytes
    );
}

/// The resident bytes of this process's mapping of `path`, from `/proc/self/smaps`.
#[cfg(target_os = "linux")]
fn mapped_rss(path: &Path) -> u64 {
    let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
    let name = path.canonicalize().unwrap();
    let name = name.to_str().unwrap();
    let mut inside = false;
    let mut rss = 0;
    for line in smaps.lines() {
        // A mapping's header line: "start-end perms offset dev inode [path]".
        let first = line.split_whitespace().next().unwrap_or("");
        if first.contains('-') && !first.ends_with(':') {
            inside = line.ends_with(name);
        } else if let (true, Some(kb)) = (inside, line.strip_prefix("Rss:")) {
            let kb: u64 = kb.trim().trim_end_matches("kB").trim().parse().unwrap();
            rss += kb * 1024;
        }
    }
    rss
}

#[test]
#[cfg(target_os = "linux")]
fn the_header_pages_are_dropped_after_open() {
    // Leaf size 1 on 14^3 vertices: 2,197 leaves and a header of about 200 KB, every page of
    // it read by the checksum at open.
    let dir = tempfile::tempdir().unwrap();
    let mut src = mem_source([14, 14, 14], DType::U8);
    let path = write_store(dir.path(), &mut src, 1);
    let store = Store::open(&path, &OpenOptions::default()).unwrap();
    let header = format::plan(store.layout(), DType::U8).unwrap().data_start;
    assert!(header > 150_000, "header of {header} bytes");
    // What may stay: pages the kernel's fault-around mapped past the header's end (one
    // 64 KiB window).
    let rss = mapped_rss(&path);
    assert!(
        rss <= 64 << 10,
        "{rss} bytes of a {header}-byte header still resident"
    );
    drop(store);
}

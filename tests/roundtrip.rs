//! Round trip through the store, across crates: input files of every format and dtype are
//! written by hand from a known function of (i, j, k), preprocessed with `store::write`, opened
//! with `Store::open`, and every stored sample (owned vertices and the clamped ghost layer) is
//! checked against that function; the real test volumes are checked against what
//! `input::open` streams; the layout queries are checked against brute force and must not
//! touch sample pages.

mod data_roundtrip;
mod support;

use data_roundtrip::{known_volume, write_input, Format};
use przsweep_octree::bricks::BrickSource;
use przsweep_octree::input::{self, InputOptions};
use przsweep_octree::store::{OpenOptions, Store, StoreSummary};
use przsweep_octree::DType;
use std::path::Path;

/// Leaf sizes tried on the 37x50x23 volume.
const LEAF_SIZES: [usize; 5] = [5, 8, 16, 32, 64];

/// Volumes with odd dims, a tiny one and a thin one.
const MAIN_DIMS: [usize; 3] = [37, 50, 23];
const SMALL_DIMS: [[usize; 3]; 2] = [[2, 2, 2], [3, 17, 2]];

/// Leaf `id` through the typed view of the store's dtype, widened to f64 for comparison;
/// also checks that a view of another dtype is refused.
fn typed_leaf(store: &Store, id: usize) -> Vec<f64> {
    let dtype = store.info().dtype;
    let wrong = if dtype == DType::U8 {
        store.leaf_u16(id).is_err()
    } else {
        store.leaf_u8(id).is_err()
    };
    assert!(wrong, "a {dtype} store handed out a view of another dtype");
    fn widen<T: Copy + Into<f64>>(v: &[T]) -> Vec<f64> {
        v.iter().map(|&x| x.into()).collect()
    }
    match dtype {
        DType::U8 => widen(store.leaf_u8(id).unwrap()),
        DType::U16 => widen(store.leaf_u16(id).unwrap()),
        DType::I16 => widen(store.leaf_i16(id).unwrap()),
        DType::F32 => widen(store.leaf_f32(id).unwrap()),
        DType::I8 => widen(store.leaf_i8(id).unwrap()),
        DType::U32 => widen(store.leaf_u32(id).unwrap()),
        DType::I32 => widen(store.leaf_i32(id).unwrap()),
        DType::F64 => widen(store.leaf_f64(id).unwrap()),
    }
}

/// Opens the store at `path` and checks it against the volume `values` (x fastest) of
/// `dims`, `dtype` and `spacing`, written with `leaf_size`; `written` is what `store::write`
/// returned.
fn check_store(
    path: &Path,
    values: &[f64],
    dims: [usize; 3],
    dtype: DType,
    spacing: [f64; 3],
    leaf_size: usize,
    written: &StoreSummary,
) {
    let ctx = format!("{} ({dtype}, {dims:?}, leaf {leaf_size})", path.display());
    let store = Store::open(path, &OpenOptions::default()).unwrap_or_else(|e| panic!("{ctx}: {e}"));
    let at = |v: [usize; 3]| values[v[0] + dims[0] * (v[1] + dims[1] * v[2])];
    // Leaves per axis: L cells each, the last one ragged (layout.rs module doc).
    let grid: [usize; 3] = std::array::from_fn(|a| (dims[a] - 1).div_ceil(leaf_size));
    let layout = store.layout();
    assert_eq!(
        layout.leaves().len(),
        grid.iter().product::<usize>(),
        "{ctx}"
    );

    let mut cell_owners = vec![0u8; (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)];
    let mut constant_leaves = 0;
    let mut as_f32 = Vec::new();
    for id in 0..layout.leaves().len() {
        let leaf = layout.leaf(id);
        let g = leaf.grid.map(|v| v as usize);
        let lo: [usize; 3] = std::array::from_fn(|a| g[a] * leaf_size);
        let hi: [usize; 3] = std::array::from_fn(|a| (lo[a] + leaf_size).min(dims[a] - 1));
        assert_eq!(leaf.cell_lo.map(|v| v as usize), lo, "{ctx} leaf {id}");
        assert_eq!(leaf.cell_hi.map(|v| v as usize), hi, "{ctx} leaf {id}");
        for k in lo[2]..hi[2] {
            for j in lo[1]..hi[1] {
                for i in lo[0]..hi[0] {
                    cell_owners[i + (dims[0] - 1) * (j + (dims[1] - 1) * k)] += 1;
                }
            }
        }
        // Owned vertices lo..=hi plus one ghost vertex per side, clamped into the volume.
        let padded: [usize; 3] = std::array::from_fn(|a| hi[a] - lo[a] + 3);
        assert_eq!(leaf.padded_dims(), padded, "{ctx} leaf {id}");
        let typed = typed_leaf(&store, id);
        BrickSource::read_leaf(&store, id, &mut as_f32).unwrap();
        let len = padded.iter().product::<usize>();
        assert_eq!((typed.len(), as_f32.len()), (len, len), "{ctx} leaf {id}");
        let (mut owned_min, mut owned_max) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut n = 0;
        for pk in 0..padded[2] {
            for pj in 0..padded[1] {
                for pi in 0..padded[0] {
                    let p = [pi, pj, pk];
                    let v: [usize; 3] =
                        std::array::from_fn(|a| (lo[a] + p[a]).saturating_sub(1).min(dims[a] - 1));
                    let want = at(v);
                    let owned = (0..3).all(|a| p[a] >= 1 && p[a] <= padded[a] - 2);
                    let what = if owned {
                        "owned vertex"
                    } else {
                        "ghost sample"
                    };
                    assert_eq!(
                        typed[n], want,
                        "{ctx} leaf {id} {what} {p:?} = vertex {v:?}"
                    );
                    assert_eq!(
                        as_f32[n].to_bits(),
                        (want as f32).to_bits(),
                        "{ctx} leaf {id} read_leaf {what} {p:?} = vertex {v:?}"
                    );
                    if owned {
                        owned_min = owned_min.min(want);
                        owned_max = owned_max.max(want);
                    }
                    n += 1;
                }
            }
        }
        assert_eq!(
            store.leaf_range(id),
            (owned_min as f32, owned_max as f32),
            "{ctx} leaf {id} range"
        );
        assert_eq!(
            store.is_constant(id),
            owned_min == owned_max,
            "{ctx} leaf {id}"
        );
        constant_leaves += (owned_min == owned_max) as usize;
    }
    assert!(
        cell_owners.iter().all(|&c| c == 1),
        "{ctx}: a cell is not in exactly one leaf"
    );
    assert_eq!(
        store.leaves_loaded(),
        2 * layout.leaves().len() as u64,
        "{ctx}"
    );

    let min = values.iter().cloned().fold(f64::INFINITY, f64::min) as f32;
    let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max) as f32;
    let s = store.summary();
    assert_eq!(s.dims, dims, "{ctx}");
    assert_eq!(s.dtype, dtype.name(), "{ctx}");
    assert_eq!(s.spacing, spacing, "{ctx}");
    assert_eq!(s.value_range, [min, max], "{ctx}");
    assert_eq!(s.leaf_size, leaf_size, "{ctx}");
    // Depth of the implicit octree over a cube of 2^depth leaves per axis.
    let max_grid = *grid.iter().max().unwrap();
    assert_eq!(1usize << s.depth, max_grid.next_power_of_two(), "{ctx}");
    assert_eq!(s.leaves, grid.iter().product::<usize>(), "{ctx}");
    assert_eq!(s.constant_leaves, constant_leaves, "{ctx}");
    assert_eq!(s.nodes, layout.nodes().len(), "{ctx}");
    assert_eq!(
        s.file_bytes,
        std::fs::metadata(path).unwrap().len(),
        "{ctx}"
    );
    assert_eq!(s.path, path.display().to_string(), "{ctx}");
    assert_eq!(store.node_range(0), (min, max), "{ctx} root range");
    assert_eq!(written, &s, "{ctx}: write and open disagree on the summary");
}

/// Writes `values` in `format` and checks the store for every leaf size in `leaf_sizes`.
fn round_trip(root: &Path, format: Format, dtype: DType, dims: [usize; 3], leaf_sizes: &[usize]) {
    let dir = root.join(format!(
        "{format:?}_{dtype}_{}x{}x{}",
        dims[0], dims[1], dims[2]
    ));
    std::fs::create_dir(&dir).unwrap();
    let values = known_volume(dtype, dims);
    let (input, opts, spacing) = write_input(&dir, format, dtype, dims, &values);
    for &leaf_size in leaf_sizes {
        let mut source = input::open(&input, &opts).unwrap_or_else(|e| panic!("{format:?}: {e}"));
        assert_eq!(source.info().dims, dims);
        let output = dir.join(format!("leaf{leaf_size}.przs"));
        let written = support::write_store(source.as_mut(), &output, leaf_size)
            .unwrap_or_else(|e| panic!("{format:?} {dtype} leaf {leaf_size}: {e}"));
        check_store(&output, &values, dims, dtype, spacing, leaf_size, &written);
    }
}

/// Every dtype on the main volume with every leaf size, and on the small ones with leaf
/// sizes 1 and 8 (1 only there: it makes one leaf per cell).
fn round_trip_format(format: Format) {
    let root = tempfile::tempdir().unwrap();
    for dtype in DType::ALL {
        round_trip(root.path(), format, dtype, MAIN_DIMS, &LEAF_SIZES);
        for dims in SMALL_DIMS {
            round_trip(root.path(), format, dtype, dims, &[1, 8]);
        }
    }
}

#[test]
fn raw_little_endian_round_trips() {
    round_trip_format(Format::RawLittle);
}

#[test]
fn raw_big_endian_round_trips() {
    round_trip_format(Format::RawBig);
}

#[test]
fn nrrd_attached_raw_round_trips() {
    round_trip_format(Format::NrrdAttachedRaw);
}

#[test]
fn nrrd_attached_gzip_round_trips() {
    round_trip_format(Format::NrrdAttachedGzip);
}

#[test]
fn nrrd_detached_round_trips() {
    round_trip_format(Format::NrrdDetached);
}

#[test]
fn nrrd_detached_multi_file_round_trips() {
    round_trip_format(Format::NrrdDetachedMulti);
}

#[test]
fn nifti_round_trips() {
    round_trip_format(Format::Nifti);
}

#[test]
fn nifti_gzip_round_trips() {
    round_trip_format(Format::NiftiGzip);
}

#[test]
fn metaimage_zlib_round_trips() {
    round_trip_format(Format::MetaImageZlib);
}

#[test]
fn vti_round_trips() {
    round_trip_format(Format::Vti);
}

#[test]
fn tiff_round_trips() {
    round_trip_format(Format::Tiff);
}

/// Streams every sample of `path` through `input::open`, widened to f64.
fn stream_all(path: &Path) -> (Vec<f64>, input::VolumeInfo) {
    let mut source = input::open(path, &InputOptions::default()).unwrap();
    let info = source.info().clone();
    let mut buf = vec![0u8; info.slice_bytes()];
    let mut flat = Vec::new();
    for _ in 0..info.dims[2] {
        source.read_slice(&mut buf).unwrap();
        info.dtype.decode_le_into(&buf, &mut flat);
    }
    (flat.into_iter().map(f64::from).collect(), info)
}

/// Preprocesses a real test volume with each leaf size and compares every stored sample
/// with what `input::open` streams.
fn real_volume(
    relative: &str,
    dims: [usize; 3],
    dtype: DType,
    spacing: [f64; 3],
    leaf_sizes: &[usize],
) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/octree/testdata")
        .join(relative);
    let (values, info) = stream_all(&path);
    assert_eq!(
        (info.dims, info.dtype, info.axes.spacing()),
        (dims, dtype, spacing)
    );
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |r, &v| {
            (r.0.min(v), r.1.max(v))
        });
    assert!(lo < hi, "{relative} is constant: a poor test volume");
    let dir = tempfile::tempdir().unwrap();
    for &leaf_size in leaf_sizes {
        let mut source = input::open(&path, &InputOptions::default()).unwrap();
        let output = dir.path().join(format!("real{leaf_size}.przs"));
        let written = support::write_store(source.as_mut(), &output, leaf_size).unwrap();
        check_store(&output, &values, dims, dtype, spacing, leaf_size, &written);
    }
}

#[test]
fn real_headsq_multi_file_nrrd() {
    real_volume(
        "headsq/quarter.nhdr",
        [64, 64, 93],
        DType::I16,
        [3.2, 3.2, 1.5],
        &[8, 32],
    );
}

#[test]
fn real_fuel_nii_gz() {
    let spacing = {
        // The header's pixdim, read independently of the reader: gunzip, f32 at bytes 80..92.
        let mut whole = Vec::new();
        let file = std::fs::File::open(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/octree/testdata/fuel.nii.gz"),
        )
        .unwrap();
        std::io::Read::read_to_end(&mut flate2::read::MultiGzDecoder::new(file), &mut whole)
            .unwrap();
        std::array::from_fn(|a| {
            f32::from_le_bytes(whole[80 + 4 * a..84 + 4 * a].try_into().unwrap()).abs() as f64
        })
    };
    real_volume("fuel.nii.gz", [64, 33, 32], DType::U8, spacing, &[5, 16]);
}

#[test]
fn queries_match_brute_force_and_touch_no_samples() {
    let dir = tempfile::tempdir().unwrap();
    let dims = MAIN_DIMS;
    let values = known_volume(DType::U16, dims);
    let (input, opts, _) = write_input(dir.path(), Format::RawLittle, DType::U16, dims, &values);
    for leaf_size in [5, 16] {
        let output = dir.path().join(format!("q{leaf_size}.przs"));
        let mut source = input::open(&input, &opts).unwrap();
        support::write_store(source.as_mut(), &output, leaf_size).unwrap();
        let store = support::open_store(&output);
        let layout = store.layout();
        let count = layout.leaves().len();
        // Each leaf's cells from its grid position alone: [g*L, min((g+1)*L, n-1)).
        let cells = |id: usize| -> ([usize; 3], [usize; 3]) {
            let g = layout.leaf(id).grid.map(|v| v as usize);
            let lo: [usize; 3] = std::array::from_fn(|a| g[a] * leaf_size);
            (
                lo,
                std::array::from_fn(|a| (lo[a] + leaf_size).min(dims[a] - 1)),
            )
        };

        let mut boxes = vec![
            ([0, 0, 0], [dims[0] - 1, dims[1] - 1, dims[2] - 1]),
            ([0, 0, 0], [1000, 1000, 1000]),
            ([3, 4, 5], [3, 20, 20]),
            ([36, 49, 22], [37, 50, 23]),
            ([leaf_size, 0, 0], [leaf_size + 1, 1, 1]),
        ];
        let mut rng = support::Lcg(leaf_size as u64);
        for _ in 0..200 {
            let lo: [usize; 3] = std::array::from_fn(|a| rng.below(dims[a]));
            let hi: [usize; 3] = std::array::from_fn(|a| lo[a] + rng.below(dims[a] + 2));
            boxes.push((lo, hi));
        }
        for (lo, hi) in boxes {
            let want: Vec<usize> = (0..count)
                .filter(|&id| {
                    let (c0, c1) = cells(id);
                    (0..3).all(|a| c0[a] < hi[a] && lo[a] < c1[a])
                })
                .collect();
            assert_eq!(
                layout.leaves_in_box(lo, hi),
                want,
                "leaf {leaf_size} box {lo:?}..{hi:?}"
            );
        }

        let dirs = [
            [1.0, 1.0, 1.0],
            [-1.0, 1.0, 1.0],
            [1.0, -0.3, 1.0],
            [0.2, 0.9, -0.4],
            [-0.5, -0.5, 0.7],
            [-1.0, -2.0, -3.0],
            [0.0, 0.0, 1.0],
            [0.0, -1.0, 0.0],
            [-1.0, 0.0, 0.5],
        ];
        for dir in dirs {
            let order = layout.leaves_front_to_back(dir);
            let mut pos = vec![usize::MAX; count];
            for (p, &id) in order.iter().enumerate() {
                assert_eq!(pos[id], usize::MAX, "leaf {id} visited twice along {dir:?}");
                pos[id] = p;
            }
            assert!(
                pos.iter().all(|&p| p != usize::MAX),
                "a leaf is missing along {dir:?}"
            );
            // Brute force over all pairs: B lies behind A when it is no nearer along every
            // axis the rays move on, and level with A on the axes they do not move on; then
            // A may occlude B and must come first.
            for a in 0..count {
                let ga = layout.leaf(a).grid;
                for b in 0..count {
                    let gb = layout.leaf(b).grid;
                    let behind = a != b
                        && (0..3).all(|x| match dir[x] {
                            d if d > 0.0 => gb[x] >= ga[x],
                            d if d < 0.0 => gb[x] <= ga[x],
                            _ => gb[x] == ga[x],
                        });
                    if behind {
                        assert!(
                            pos[a] < pos[b],
                            "leaf {a} after {b} along {dir:?} (leaf {leaf_size})"
                        );
                    }
                }
            }
        }
        let _ = store.summary();
        assert_eq!(
            (store.leaves_loaded(), store.bytes_touched()),
            (0, 0),
            "queries touched samples"
        );
        // The counters do count: one leaf read moves both.
        let bytes = store.leaf_bytes(1).unwrap().len() as u64;
        assert_eq!((store.leaves_loaded(), store.bytes_touched()), (1, bytes));
    }
}

use super::*;

/// The mask of the top-left `width × height` of `grid`.
fn mask_of_part<const W: usize, const H: usize>(grid: &[[bool; W]; H], width: usize, height: usize) -> Mask {
    let mut m: Mask = Mask::new();
    assert!(m.reset(width, height));
    for (y, row) in grid.iter().enumerate().take(height) {
        for (x, &on) in row.iter().enumerate().take(width) {
            if on {
                m.row_mut(y)[x / 64] |= 1 << (x % 64);
            }
        }
    }
    m
}

fn mask_of(grid: &[[bool; 130]; 40]) -> Mask {
    mask_of_part(grid, 130, 40)
}

#[test]
fn components_match_a_flood_fill() {
    let mut state = 99u64;
    let mut grid = [[false; 130]; 40];
    for row in grid.iter_mut() {
        for cell in row.iter_mut() {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *cell = (state >> 61) < 3; // ~37 % density: many shapes, merges, U-turns
        }
    }
    let mut labeller = Labeller::new();
    let blobs = labeller.label(&mask_of(&grid)).unwrap();
    let (components, _) = reference(&grid, 130, 40);
    let centroid = |c: &Component| {
        let n = f64::from(c.area);
        (c.area, c.sums[0] as f64 / n, c.sums[1] as f64 / n)
    };
    let mut want: heapless::Vec<(u32, f64, f64), 4800> = components.iter().map(centroid).collect();
    want.sort_by_key(|w| core::cmp::Reverse(w.0));
    assert_eq!(blobs.kept.len() + blobs.dropped as usize, want.len());
    // The kept are the largest.
    let smallest_kept = blobs.kept.iter().map(|b| b.area).min().unwrap();
    assert!(smallest_kept >= want[MAX_BLOBS - 1].0);
    for blob in &blobs.kept {
        let (cx, cy) = blob.centroid();
        assert!(
            want.iter().any(|&(n, x, y)| n == blob.area && (x - cx).abs() < 1e-9 && (y - cy).abs() < 1e-9),
            "blob of {} px at ({cx}, {cy}) not in the flood fill",
            blob.area
        );
    }
}

/// A reference component: area, box, integer moments.
#[derive(Clone, Copy, Debug)]
struct Component {
    area: u32,
    bbox: [u16; 4],
    sums: [u64; 5],
}

const W: usize = 200;
const H: usize = 48;

/// Flood fill (8-connected) of the top-left `width × height` of `grid` (at most W × H
/// pixels), components in order of their first pixel in raster order, and the number
/// of runs.
fn reference<const GW: usize, const GH: usize>(
    grid: &[[bool; GW]; GH],
    width: usize,
    height: usize,
) -> (heapless::Vec<Component, 4800>, usize) {
    assert!(width * height <= W * H);
    let mut seen = [[false; GW]; GH];
    let mut out = heapless::Vec::new();
    let mut runs = 0;
    for y0 in 0..height {
        for x0 in 0..width {
            if grid[y0][x0] && (x0 == 0 || !grid[y0][x0 - 1]) {
                runs += 1;
            }
            if !grid[y0][x0] || seen[y0][x0] {
                continue;
            }
            let mut stack: heapless::Vec<(usize, usize), { W * H }> = heapless::Vec::new();
            stack.push((x0, y0)).unwrap();
            seen[y0][x0] = true;
            let mut c = Component { area: 0, bbox: [u16::MAX, u16::MAX, 0, 0], sums: [0; 5] };
            while let Some((x, y)) = stack.pop() {
                let (xu, yu) = (x as u64, y as u64);
                c.area += 1;
                c.bbox = [
                    c.bbox[0].min(x as u16),
                    c.bbox[1].min(y as u16),
                    c.bbox[2].max(x as u16),
                    c.bbox[3].max(y as u16),
                ];
                for (s, v) in c.sums.iter_mut().zip([xu, yu, xu * xu, yu * yu, xu * yu]) {
                    *s += v;
                }
                for yy in y.saturating_sub(1)..=(y + 1).min(height - 1) {
                    for xx in x.saturating_sub(1)..=(x + 1).min(width - 1) {
                        if grid[yy][xx] && !seen[yy][xx] {
                            seen[yy][xx] = true;
                            stack.push((xx, yy)).unwrap();
                        }
                    }
                }
            }
            out.push(c).unwrap();
        }
    }
    (out, runs)
}

#[test]
fn labelling_matches_a_reference_on_random_masks() {
    let mut state = 7u64;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        state >> 33
    };
    let mut labeller = Labeller::new();
    let (mut overflowed, mut ties) = (0, 0);
    for case in 0..400 {
        let width = match case % 4 {
            0 => 64,
            1 => 128,
            _ => 1 + next() as usize % W,
        };
        let height = 1 + next() as usize % H;
        // Densities from sparse specks to near-solid; sometimes 1–3 px squares.
        let density = next() % 100;
        let squares = case % 3 == 0;
        let mut grid = [[false; W]; H];
        if squares {
            for _ in 0..(density as usize * width * height / 400) {
                let (x, y, side) =
                    (next() as usize % width, next() as usize % height, 1 + next() as usize % 3);
                for row in grid.iter_mut().take((y + side).min(height)).skip(y) {
                    for cell in row.iter_mut().take((x + side).min(width)).skip(x) {
                        *cell = true;
                    }
                }
            }
        } else {
            for row in grid.iter_mut().take(height) {
                for cell in row.iter_mut().take(width) {
                    *cell = next() % 100 < density;
                }
            }
        }
        let mut m = mask_of_part(&grid, width, height);
        // Bits past the width are not pixels.
        if width % 64 != 0 && case % 2 == 1 {
            for y in 0..height {
                m.row_mut(y)[width / 64] |= !0u64 << (width % 64);
            }
        }
        let (components, runs) = reference(&grid, width, height);
        let Ok(blobs) = labeller.label(&m) else {
            assert!(runs > MAX_RUNS, "case {case}: {runs} runs");
            continue;
        };
        assert_eq!(blobs.runs, runs, "case {case}");
        // The kept, in slot order: the first MAX_BLOBS components, then each larger than
        // the smallest kept (the latest of equals) takes its slot.
        let mut kept: heapless::Vec<usize, MAX_BLOBS> = heapless::Vec::new();
        for (i, c) in components.iter().enumerate() {
            if kept.push(i).is_err() {
                let weakest = (0..MAX_BLOBS)
                    .min_by_key(|&s| (components[kept[s]].area, core::cmp::Reverse(kept[s])))
                    .unwrap();
                if components[kept[weakest]].area < c.area {
                    kept[weakest] = i;
                }
            }
        }
        // These are the largest, ties to the earlier.
        let mut order: heapless::Vec<usize, 4800> = (0..components.len()).collect();
        order.sort_unstable_by_key(|&i| (core::cmp::Reverse(components[i].area), i));
        let mut sorted = kept.clone();
        sorted.sort_unstable();
        let mut largest: heapless::Vec<usize, MAX_BLOBS> = order.iter().copied().take(MAX_BLOBS).collect();
        largest.sort_unstable();
        assert_eq!(sorted, largest, "case {case}");
        assert_eq!(blobs.dropped as usize, components.len() - kept.len(), "case {case}");
        assert_eq!(blobs.kept.len(), kept.len(), "case {case}");
        if components.len() > MAX_BLOBS {
            overflowed += 1;
            let last = components[order[MAX_BLOBS - 1]].area;
            ties += usize::from(components[order[MAX_BLOBS]].area == last);
        }
        for (blob, &i) in blobs.kept.iter().zip(&kept) {
            let c = components[i];
            assert_eq!(blob.area, c.area, "case {case}");
            assert_eq!(blob.bbox, c.bbox, "case {case}");
            assert_eq!(blob.sums, c.sums.map(|v| v as f64), "case {case}");
            assert!(blob.sums.iter().all(|v| v.is_sign_positive()));
        }
        // Filling keeps the box and never loses area.
        for i in 0..blobs.kept.len() {
            let filled = labeller.filled(i).unwrap();
            assert_eq!(filled.bbox, blobs.kept[i].bbox);
            assert!(filled.area >= blobs.kept[i].area);
        }
    }
    assert!(overflowed > 50 && ties > 10, "{overflowed} {ties}");
}

#[test]
fn exactly_max_runs_is_not_an_error() {
    // 256 one-pixel runs per row of 512 px, rows apart: 16 rows are MAX_RUNS runs.
    for (rows, ok) in [(16, true), (17, false)] {
        let mut m: Mask = Mask::new();
        assert!(m.reset(512, 2 * rows));
        for y in 0..rows {
            for w in m.row_mut(2 * y) {
                *w = 0x5555_5555_5555_5555;
            }
        }
        let got = Labeller::new().label(&m);
        assert_eq!(got.is_ok(), ok);
        if let Ok(blobs) = got {
            assert_eq!((blobs.runs, blobs.kept.len(), blobs.dropped), (MAX_RUNS, MAX_BLOBS, 4064));
        }
    }
}

#[test]
fn a_filled_disc_has_its_radius_as_semi_axes() {
    let mut grid = [[false; 130]; 40];
    for (y, row) in grid.iter_mut().enumerate() {
        for (x, cell) in row.iter_mut().enumerate() {
            let (dx, dy) = (x as f64 - 60.3, y as f64 - 19.6);
            *cell = dx * dx + dy * dy <= 15.0 * 15.0;
        }
    }
    let blobs = Labeller::new().label(&mask_of(&grid)).unwrap();
    assert_eq!(blobs.kept.len(), 1);
    let (major, minor) = blobs.kept[0].semi_axes();
    assert!((major - 15.0).abs() < 0.3 && (minor - 15.0).abs() < 0.3, "{major} {minor}");
    assert!(blobs.kept[0].roundness() > 0.97);
    let (cx, cy) = blobs.kept[0].centroid();
    assert!((cx - 60.3).abs() < 0.1 && (cy - 19.6).abs() < 0.1);
}

#[test]
fn a_sampled_disc_upscales_to_the_disc() {
    // A disc of radius 30 px centred at (131.7, 40.2) sampled every 3rd pixel and row
    // (the mask holds the samples): upscaled, it is the disc in window pixels.
    let (step, r) = (3usize, 30.0);
    let mut grid = [[false; 130]; 40];
    for (j, row) in grid.iter_mut().enumerate() {
        for (i, cell) in row.iter_mut().enumerate() {
            let (dx, dy) = ((step * i) as f64 - 131.7, (step * j) as f64 - 40.2);
            *cell = dx * dx + dy * dy <= r * r;
        }
    }
    let window = Window { x: 0, y: 0, width: 390, height: 120 };
    let blobs = Labeller::new().label(&mask_of(&grid)).unwrap().upscaled(step as u32, &window);
    let disc = blobs.kept[0];
    let (cx, cy) = disc.centroid();
    let area = core::f64::consts::PI * r * r;
    assert!((f64::from(disc.area) - area).abs() < 0.03 * area, "{} vs {area}", disc.area);
    assert!((cx - 131.7).abs() < 0.3 && (cy - 40.2).abs() < 0.3, "({cx}, {cy})");
    let (major, minor) = disc.semi_axes();
    assert!((major - r).abs() < 0.5 && (minor - r).abs() < 0.5, "{major} {minor}");
    // The box covers the sampled blocks: from the first sample to the last's block end.
    assert_eq!(disc.bbox, [102, 12, 161, 71]);
}

#[test]
fn a_disc_with_a_hole_is_filled_back() {
    let mut grid = [[false; 130]; 40];
    for (y, row) in grid.iter_mut().enumerate() {
        for (x, cell) in row.iter_mut().enumerate() {
            let (dx, dy) = (x as f64 - 60.0, y as f64 - 20.0);
            let r2 = dx * dx + dy * dy;
            // A 12 px disc with an off-centre 4 px hole (a highlight).
            let (hx, hy) = (x as f64 - 55.0, y as f64 - 16.0);
            *cell = r2 <= 144.0 && hx * hx + hy * hy > 16.0;
        }
    }
    let mut labeller = Labeller::new();
    let blobs = labeller.label(&mask_of(&grid)).unwrap();
    let holed = blobs.kept[0].centroid();
    let filled = labeller.filled(0).unwrap().centroid();
    assert!((holed.0 - 60.0).abs() > 0.1, "the hole must matter: {holed:?}");
    assert!((filled.0 - 60.0).abs() < 1e-9 && (filled.1 - 20.0).abs() < 1e-9, "{filled:?}");
    assert!(labeller.filled(5).is_none());
}

#[test]
fn too_many_runs_is_an_error() {
    // A checkerboard of 130 × 40 has 65 runs per row: 2600 < 4096; 2 px stripes of a
    // 512 × 128 mask would have 128 per row: 16384 > 4096.
    let mut m: Mask = Mask::new();
    assert!(m.reset(512, 128));
    for y in 0..128 {
        for w in m.row_mut(y) {
            *w = 0x5555_5555_5555_5555;
        }
    }
    assert_eq!(Labeller::new().label(&m).unwrap_err(), LabelError::TooManyRuns);
}

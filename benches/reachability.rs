//! BFS from a start plus the reachability cost of every region, on 9x9 and 64x64 maps.
//!
//! Run: `cargo bench -p stl-maze --bench reachability`.

use criterion::{Criterion, criterion_group, criterion_main};
use stl_maze::{Cell, perfect_maze, place_regions};

fn bench(c: &mut Criterion) {
    for n in [9usize, 64] {
        let size = if n % 2 == 0 { n + 1 } else { n };
        let mut m = perfect_maze(size, size, 12.0, 0.25, 1).unwrap();
        // 64 x 64 from a 65 x 65 maze: drop the last row/column of border wall.
        if size != n {
            let text = m.to_text().unwrap();
            let rows: Vec<String> = text.lines().take(n).map(|l| l[..n].to_string()).collect();
            m = stl_maze::Maze::from_text(&rows.join("\n"), 12.0).unwrap();
        }
        place_regions(&mut m, 5, 2, &[], 1).unwrap();
        let start = Cell::new(1, 1);
        c.bench_function(&format!("bfs_and_region_costs_{n}x{n}"), |b| {
            b.iter(|| {
                let r = m.bfs(start).unwrap();
                m.regions()
                    .iter()
                    .map(|reg| r.region_cost(reg).unwrap_or(u32::MAX))
                    .sum::<u32>()
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);

use relight::*;
fn main() {
    let s = "/work/shared/data/faces";
    let r = Relighter::new();
    let a = LoadedPhoto::load(format!("{s}/obama2.jpg").as_ref(), None).unwrap();
    let b = LoadedPhoto::load(format!("{s}/biden.jpg").as_ref(), None).unwrap();
    let o = AnalyzeOptions {
        back: BackMode::None,
        ..Default::default()
    };
    let fa = r.analyze(&a, &o).unwrap().remove(0);
    let fb = r.analyze(&b, &o).unwrap().remove(0);
    let rho = fa.max_albedo(&a.linear, 0.02, 0.99);
    println!("rho {rho:?}");
    let relit = relight(
        &a,
        &[RelightJob {
            analysis: &fa,
            target: fb.estimate.sh,
        }],
        &RelightOptions {
            repair: RepairMode::Off,
            ..Default::default()
        },
    )
    .unwrap();
    let m = &fa.maps;
    let w = m.window;
    let mut v: Vec<(f32, usize)> = (0..m.normals.len())
        .filter(|&i| m.mask[i] > 0.9)
        .map(|i| {
            let (x, y) = (w.x0 + (i as u32 % w.width), w.y0 + (i as u32 / w.width));
            let p = relit.image.get(x, y);
            (p[0] + p[1] + p[2], i)
        })
        .collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(_, i) in v.iter().take(12) {
        let (x, y) = (w.x0 + (i as u32 % w.width), w.y0 + (i as u32 / w.width));
        let n = m.normals[i];
        let ea = fa.estimate.sh.eval(n);
        let eb = fb.estimate.sh.eval(n);
        println!("({x},{y}) reg {} w {:.2} n [{:.2},{:.2},{:.2}] I {:?} EA [{:.3},{:.3},{:.3}] EB [{:.3},{:.3},{:.3}] out {:?}", m.region[i], fa.estimate.weights[i], n[0], n[1], n[2], a.linear.get(x,y), ea[0], ea[1], ea[2], eb[0], eb[1], eb[2], relit.image.get(x, y));
    }
}

fn main() {
    let scene = bundlebake::scene::Scene::load(std::path::Path::new(&std::env::args().nth(1).unwrap()), 1).unwrap();
    for inst in &scene.instances {
        if inst.node_name != std::env::args().nth(2).unwrap() { continue; }
        for t in &inst.triangles {
            let p = t.map(|i| inst.positions[i as usize]);
            let n = (p[1]-p[0]).cross(p[2]-p[0]).normalize();
            let sn = inst.normals[t[0] as usize];
            println!("face {:?} shading {:?} centroid {:?}", n, sn, (p[0]+p[1]+p[2])/3.0);
        }
    }
}

//! XDMF companions: the HDF5 data is laid out as the XML says (z slowest),
//! and the XML references the datasets that exist.
use data_schema::xdmf::{read_grid_field, write_grid_fields, write_points, Attribute, GridData, GridGeometry, Values};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("agglo-xdmf-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn grid_fields_are_transposed_to_z_slowest_with_matching_xml() {
    let grid = GridGeometry { n: [4, 3, 2], origin: [-2.0, -1.0, 0.5], spacing: [0.5, 0.25, 0.125] };
    let [nx, ny, nz] = grid.n;
    // Scalar = the node's x index, vector = (ix, iy, iz): easy to check after transposition.
    let mut s = Vec::new();
    let mut v = Vec::new();
    for ix in 0..nx {
        for iy in 0..ny {
            for iz in 0..nz {
                s.push(ix as f64);
                v.push([ix as f64, iy as f64, iz as f64]);
            }
        }
    }
    let (h5, xmf) = (tmp("f.h5"), tmp("f.xmf"));
    write_grid_fields(&h5, &xmf, &grid, &[Attribute { name: "ix", values: Values::Scalar(&s) }, Attribute { name: "u", values: Values::Vector(&v) }], Some(1.5)).unwrap();
    let f = hdf5::File::open(&h5).unwrap();
    let a = f.dataset("ix").unwrap().read_dyn::<f64>().unwrap();
    assert_eq!(a.shape(), &[nz, ny, nx]);
    let u = f.dataset("u").unwrap().read_dyn::<f64>().unwrap();
    assert_eq!(u.shape(), &[nz, ny, nx, 3]);
    for iz in 0..nz {
        for iy in 0..ny {
            for ix in 0..nx {
                assert_eq!(a[[iz, iy, ix]], ix as f64);
                assert_eq!(u[[iz, iy, ix, 0]], ix as f64);
                assert_eq!(u[[iz, iy, ix, 1]], iy as f64);
                assert_eq!(u[[iz, iy, ix, 2]], iz as f64);
            }
        }
    }
    let xml = std::fs::read_to_string(&xmf).unwrap();
    assert!(xml.contains(r#"TopologyType="3DCoRectMesh" Dimensions="2 3 4""#), "{xml}");
    assert!(xml.contains("5e-1 -1e0 -2e0"), "origin z y x: {xml}");
    assert!(xml.contains("1.25e-1 2.5e-1 5e-1"), "spacing z y x: {xml}");
    assert!(xml.contains(r#"Dimensions="2 3 4 3""#) && xml.contains("f.h5:/u"));
    assert!(xml.contains(r#"<Time Value="1.5e0"/>"#));
    // And back: geometry, time and agglo's layout are restored exactly.
    let (g2, t2, d) = read_grid_field(&h5, "u").unwrap();
    assert_eq!((g2, t2), (grid, Some(1.5)));
    assert_eq!(d, GridData::Vector(v));
    assert_eq!(read_grid_field(&h5, "ix").unwrap().2, GridData::Scalar(s));
    let e = read_grid_field(&h5, "nope").unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("missing dataset") && e.contains("ix"), "{e}");
}

#[test]
fn point_sets_carry_their_attributes() {
    let pos = vec![[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]];
    let origin = vec![0i64, 1, 1];
    let w = vec![0.5, 0.25, 0.125];
    let (h5, xmf) = (tmp("p.h5"), tmp("p.xmf"));
    write_points(&h5, &xmf, &pos, &[Attribute { name: "origin", values: Values::Int(&origin) }, Attribute { name: "w", values: Values::Scalar(&w) }], None).unwrap();
    let f = hdf5::File::open(&h5).unwrap();
    assert_eq!(f.dataset("position").unwrap().read_raw::<f64>().unwrap(), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    assert_eq!(f.dataset("origin").unwrap().read_raw::<i64>().unwrap(), origin);
    let xml = std::fs::read_to_string(&xmf).unwrap();
    assert!(xml.contains(r#"TopologyType="Polyvertex" NumberOfElements="3""#));
    assert_eq!(f.dataset("connectivity").unwrap().read_raw::<i64>().unwrap(), vec![0, 1, 2]);
    assert!(xml.contains("p.h5:/connectivity"));
    assert!(xml.contains("p.h5:/position") && xml.contains("p.h5:/origin") && xml.contains(r#"NumberType="Int""#));
    // Wrong lengths are refused, naming the attribute.
    let err = write_points(&h5, &xmf, &pos, &[Attribute { name: "w", values: Values::Scalar(&w[..2]) }], None).unwrap_err();
    assert_eq!(err.location, "w");
}

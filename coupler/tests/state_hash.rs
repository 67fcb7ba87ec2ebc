//! `summary.json`'s `state_hash` covers the whole state the participants hold: a change of any
//! particle's density, internal energy, smoothing length or velocity (inside the contact box or
//! not), of a structure field, or of a checkpoint byte changes it.

use coupler::run::{state_hash, FinalState};
use protocol::participant::{Field, OutputFrame, StateReport};

struct Held {
    reports: Vec<StateReport>,
    frames: Vec<OutputFrame>,
    checkpoints: Vec<Vec<u8>>,
}

impl Held {
    fn hash(&self) -> String {
        let parts: Vec<FinalState> = (0..self.reports.len())
            .map(|i| FinalState {
                report: &self.reports[i],
                frame: Some(&self.frames[i]),
                checkpoint: Some(&self.checkpoints[i]),
            })
            .collect();
        state_hash(&parts)
    }
}

fn scalar(name: &str, values: Vec<f64>) -> Field {
    Field {
        name: name.into(),
        components: 1,
        values,
    }
}

/// Three gas particles of which the report (the contact box) holds particle 1 only, and a
/// three-node film.
fn held() -> Held {
    let x = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    let v = [[0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.0, 0.0]];
    let fluid_report = StateReport {
        step: 5,
        positions: vec![x[1]],
        velocities: vec![v[1]],
        ids: vec![1],
        ..Default::default()
    };
    let fluid_frame = OutputFrame {
        step: 5,
        positions: x.clone(),
        fixed_points: vec![[9.0; 3]],
        point_fields: vec![
            Field {
                name: "velocity".into(),
                components: 3,
                values: v.iter().flatten().copied().collect(),
            },
            scalar("density", vec![1.0, 1.1, 1.2]),
            scalar("internal_energy", vec![2.0, 2.1, 2.2]),
            scalar("smoothing_length", vec![0.5, 0.5, 0.5]),
        ],
        ..Default::default()
    };
    let film = vec![[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 2.0, 0.0]];
    let film_report = StateReport {
        step: 5,
        positions: film.clone(),
        velocities: vec![[0.0; 3]; 3],
        ..Default::default()
    };
    let film_frame = OutputFrame {
        step: 5,
        positions: film,
        cell_fields: vec![Field {
            name: "stress_principal".into(),
            components: 3,
            values: vec![1e6, 2e5, 0.0],
        }],
        ..Default::default()
    };
    Held {
        reports: vec![fluid_report, film_report],
        frames: vec![fluid_frame, film_frame],
        checkpoints: vec![vec![1, 2, 3], vec![4, 5]],
    }
}

#[test]
fn the_same_state_gives_the_same_hash() {
    assert_eq!(held().hash(), held().hash());
    assert_eq!(held().hash().len(), 16);
}

#[test]
fn every_part_of_the_held_state_moves_the_hash() {
    let base = held().hash();
    fn field(h: &mut Held, p: usize, name: &str, k: usize) {
        let fr = &mut h.frames[p];
        let f = fr
            .point_fields
            .iter_mut()
            .chain(fr.cell_fields.iter_mut())
            .find(|f| f.name == name)
            .unwrap();
        f.values[k] = f64::from_bits(f.values[k].to_bits() + 1);
    }
    type Change = Box<dyn Fn(&mut Held)>;
    let changes: Vec<(&str, Change)> = vec![
        (
            "density of a particle",
            Box::new(|h| field(h, 0, "density", 2)),
        ),
        (
            "internal energy of a particle",
            Box::new(|h| field(h, 0, "internal_energy", 0)),
        ),
        (
            "smoothing length of a particle",
            Box::new(|h| field(h, 0, "smoothing_length", 1)),
        ),
        (
            "velocity of a particle outside the contact box",
            Box::new(|h| field(h, 0, "velocity", 6)),
        ),
        (
            "stress of a film element",
            Box::new(|h| field(h, 1, "stress_principal", 1)),
        ),
        (
            "a byte of the fluid's checkpoint",
            Box::new(|h| h.checkpoints[0][2] ^= 1),
        ),
        (
            "a byte of the structure's checkpoint",
            Box::new(|h| h.checkpoints[1][0] ^= 0x80),
        ),
        ("a reported id", Box::new(|h| h.reports[0].ids[0] = 2)),
        (
            "a wall particle",
            Box::new(|h| h.frames[0].fixed_points[0][1] = 8.0),
        ),
        (
            "a value moved from one field to the next",
            Box::new(|h| {
                let d = h.frames[0].point_fields[1].values.pop().unwrap();
                h.frames[0].point_fields[2].values.insert(0, d);
            }),
        ),
    ];
    for (what, change) in changes {
        let mut h = held();
        change(&mut h);
        assert_ne!(h.hash(), base, "{what} left state_hash unchanged");
    }
}

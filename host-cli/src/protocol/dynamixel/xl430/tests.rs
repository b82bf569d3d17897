//! The simulated XL430-W250 against the e-Manual's bytes: its control
//! table, every instruction and the errors it answers with.

use super::super::tests::crc;
use super::*;

/// An instruction packet by hand: header, ID, length, instruction,
/// parameters, CRC.
fn packet(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
    let len = (params.len() + 3) as u16;
    let mut p = vec![0xFF, 0xFF, 0xFD, 0x00, id];
    p.extend_from_slice(&len.to_le_bytes());
    p.push(inst);
    p.extend_from_slice(params);
    let c = crc(&p);
    p.extend_from_slice(&c.to_le_bytes());
    p
}

/// A status packet by hand.
fn status_of(id: u8, error: u8, data: &[u8]) -> Vec<u8> {
    let mut params = vec![error];
    params.extend_from_slice(data);
    packet(id, 0x55, &params)
}

fn feed(dev: &mut Xl430Bus, t: f64, bytes: &[u8]) -> Vec<(Option<Duration>, Vec<u8>)> {
    let mut bus = Bus::new(None).unwrap();
    let mut reply = Reply::default();
    for &b in bytes {
        dev.receive(t, b, &mut bus, &mut reply);
    }
    reply.take()
}

fn bus(ids: &[u8]) -> Xl430Bus {
    Xl430Bus::new(&Setup {
        ids: ids.to_vec(),
        instant: false,
        ..Default::default()
    })
}

#[test]
fn ping_answers_model_1060_and_broadcast_ping_answers_in_id_order() {
    let mut dev = bus(&[5, 1, 2]);
    let r = feed(&mut dev, 0.0, &packet(1, 0x01, &[]));
    let rdt = Some(Duration::from_micros(500));
    assert_eq!(r, [(rdt, status_of(1, 0, &[0x24, 0x04, 46]))]);
    // An ID not on the bus: nothing.
    assert!(feed(&mut dev, 0.0, &packet(3, 0x01, &[])).is_empty());
    let r = feed(&mut dev, 0.0, &packet(0xFE, 0x01, &[]));
    let ids: Vec<u8> = r.iter().map(|(_, b)| b[4]).collect();
    assert_eq!(ids, [1, 2, 5]);
    assert!(r.iter().all(|(d, _)| *d == rdt));
}

#[test]
fn refused_writes_answer_the_e_manuals_error_numbers() {
    let mut dev = bus(&[1]);
    let w = |addr: u16, data: &[u8]| {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(data);
        packet(1, 0x03, &p)
    };
    let err = |dev: &mut Xl430Bus, bytes: Vec<u8>| {
        let r = feed(dev, 0.0, &bytes);
        assert_eq!(r.len(), 1, "{bytes:02X?}");
        r[0].1[8]
    };
    assert_eq!(err(&mut dev, w(0, &[1, 2])), 0x07); // Model Number: read only
    assert_eq!(err(&mut dev, w(11, &[17])), 0x04); // Operating Mode 0–16
    assert_eq!(err(&mut dev, w(116, &5000u32.to_le_bytes())), 0x06); // past 4095
    assert_eq!(err(&mut dev, w(116, &[0, 8])), 0x05); // half of Goal Position
    assert_eq!(err(&mut dev, w(64, &[1])), 0x00); // torque on
    assert_eq!(err(&mut dev, w(7, &[9])), 0x07); // EEPROM locked now
    assert_eq!(err(&mut dev, packet(1, 0x42, &[])), 0x02); // no such instruction
    assert_eq!(err(&mut dev, packet(1, 0x05, &[])), 0x02); // Action, nothing registered
    let mut bad = packet(1, 0x01, &[]);
    *bad.last_mut().unwrap() ^= 1;
    assert_eq!(feed(&mut dev, 0.0, &bad)[0].1, status_of(1, 0x03, &[]));
    // Status Return Level 1 (from the write that sets it on): a write
    // goes unanswered, a read not.
    assert!(feed(&mut dev, 0.0, &w(68, &[1])).is_empty());
    assert!(feed(&mut dev, 0.0, &w(65, &[1])).is_empty());
    let r = feed(&mut dev, 0.0, &packet(1, 0x02, &[65, 0, 1, 0]));
    assert_eq!(r[0].1, status_of(1, 0, &[1]));
}

#[test]
fn a_move_follows_the_profile_in_closed_form() {
    let mut dev = bus(&[1]);
    let w = |addr: u16, data: &[u8]| {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(data);
        packet(1, 0x03, &p)
    };
    feed(&mut dev, 0.0, &w(112, &100u32.to_le_bytes()));
    feed(&mut dev, 0.0, &w(108, &50u32.to_le_bytes()));
    feed(&mut dev, 0.0, &w(64, &[1]));
    feed(&mut dev, 1.0, &w(116, &3072u32.to_le_bytes()));
    // 1024 ticks at v = 100 × 0.229 × 4096 / 60 and a = 50 × 214.577 ×
    // 4096 / 3600: a trapezoid of D/v + v/a.
    let v = 100.0 * 0.229 * 4096.0 / 60.0;
    let a = 50.0 * 214.577 * 4096.0 / 3600.0;
    let total = 1024.0 / v + v / a;
    let at = |dev: &mut Xl430Bus, t: f64| {
        let r = feed(dev, 1.0 + t, &packet(1, 0x02, &[132, 0, 4, 0]));
        i32::from_le_bytes(r[0].1[9..13].try_into().unwrap())
    };
    // Halfway in time is halfway in distance (the trapezoid is
    // symmetric); a quarter in, the ramp is done (v/a < total/4).
    assert_eq!(at(&mut dev, total / 2.0), 2560);
    let ramp = v / a;
    let quarter = 2048.0 + v * ramp / 2.0 + v * (total / 4.0 - ramp);
    assert_eq!(at(&mut dev, total / 4.0), quarter.round() as i32);
    let moving =
        |dev: &mut Xl430Bus, t: f64| feed(dev, 1.0 + t, &packet(1, 0x02, &[122, 0, 1, 0]))[0].1[9];
    assert_eq!(moving(&mut dev, total - 0.01), 1);
    assert_eq!(moving(&mut dev, total + 0.01), 0);
    assert_eq!(at(&mut dev, total + 0.01), 3072);
}

#[test]
fn servos_start_at_the_factory_rate_and_answer_only_a_line_at_their_own() {
    let mut dev = bus(&[1, 2]);
    // Factory: Baud Rate 1, 57 600; a line at 1 Mbps hears nothing.
    dev.line(1_000_000);
    assert!(feed(&mut dev, 0.0, &packet(0xFE, 0x01, &[])).is_empty());
    dev.line(57_600);
    let r = feed(&mut dev, 0.0, &packet(1, 0x02, &[8, 0, 1, 0]));
    assert_eq!(r[0].1, status_of(1, 0, &[1]));
    // Set to 1 Mbps (3): answered at the old rate, then deaf to it …
    let r = feed(&mut dev, 0.0, &packet(1, 0x03, &[8, 0, 3]));
    assert_eq!(r[0].1, status_of(1, 0, &[]));
    assert!(feed(&mut dev, 0.0, &packet(1, 0x01, &[])).is_empty());
    let r = feed(&mut dev, 0.0, &packet(0xFE, 0x01, &[]));
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].1[4], 2);
    // … and heard at the new one, alone.
    dev.line(1_000_000);
    let r = feed(&mut dev, 0.0, &packet(0xFE, 0x01, &[]));
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].1[4], 1);
}

#[test]
fn indirect_data_reads_and_writes_where_its_address_points() {
    let mut dev = bus(&[1]);
    let w = |addr: u16, data: &[u8]| {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(data);
        packet(1, 0x03, &p)
    };
    // Indirect Address 1–4 → Goal Position's four bytes.
    for k in 0..4u16 {
        feed(&mut dev, 0.0, &w(168 + 2 * k, &(116 + k).to_le_bytes()));
    }
    feed(&mut dev, 0.0, &w(224, &1234u32.to_le_bytes()));
    let r = feed(&mut dev, 0.0, &packet(1, 0x02, &[116, 0, 4, 0]));
    assert_eq!(r[0].1, status_of(1, 0, &1234u32.to_le_bytes()));
    let r = feed(&mut dev, 0.0, &packet(1, 0x02, &[224, 0, 4, 0]));
    assert_eq!(r[0].1, status_of(1, 0, &1234u32.to_le_bytes()));
}

//! Recordings: ROS 2 MCAP and ROS 1 / RealSense bags, opened and read message by message, each message
//! decoded from its schema. The first byte picks the container; the rest is the file. (SQLite3 bags are
//! read by SQLite itself and are not fuzzed here.)
#![no_main]

#[path = "scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let name = if pick % 2 == 0 { "rec.mcap" } else { "rec.bag" };
    let p = scratch::file(name, body);
    let Ok(mut rec) = truss_ros::Recording::open(&p) else {
        return;
    };
    // Bounded: a fuzzed file holds at most a few thousand messages.
    for _ in 0..10_000 {
        match rec.next_message() {
            Ok(Some((message, index))) => {
                let _ = rec.decode(&message, index);
            }
            Ok(None) | Err(_) => break,
        }
    }
});

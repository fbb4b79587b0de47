//! The accuracy–cost table: errors fall as dt falls, at second order.

use fivefold::dem::validation::convergence_table;

#[test]
fn errors_fall_with_dt_at_second_order() {
    let rows = convergence_table();
    for test in ["test1", "test2"] {
        let r: Vec<_> = rows.iter().filter(|r| r.test == test).collect();
        assert_eq!(r.len(), 5);
        for w in r.windows(2) {
            // Each halving of dt cuts the force error; the overall trend is second order.
            assert!(
                w[1].err_force < w[0].err_force,
                "{test}: {} → {}",
                w[0].err_force,
                w[1].err_force
            );
        }
        let order = (r[0].err_force / r[4].err_force).log2() / 4.0;
        println!("{test}: observed order of F_max error {order:.2}");
        assert!(order > 1.6, "{test}: order {order}");
        assert!(r[4].steps > r[0].steps * 10, "cost grows as dt falls");
    }
    let e: Vec<_> = rows.iter().filter(|r| r.test == "test3_e0.9").collect();
    assert!(e[4].err_restitution < e[0].err_restitution);
}

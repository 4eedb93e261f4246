//! The calibration wizard's order on the default configuration, in process (see
//! `common::wizard`; the `wire` tests run it over the wire).

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_wizard_order_ends_the_fixture_stage_at_the_park_pose_and_the_panel_clamps_on_clear() {
    crate::common::wizard::wizard_order(
        "collision-wizard",
        &[("FEATHERLIFT_CELL_AUTOMATIC_SPEED_SCALE", "1.0")],
    )
    .await;
}

//! Embedded blueprints: recordings open ready to use.

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView,
    Vertical,
};

use super::layout::Paths;

/// Score plots: one tab per scene (IDs restart per scene, and each tab fits its own frames).
fn scores(p: &Paths, scenes: &[String]) -> rerun::blueprint::ContainerLike {
    if scenes.len() <= 1 || scenes.len() > 16 {
        return TimeSeriesView::new(format!("{}: scores c, ĉ, s", p.run))
            .with_origin(format!("/{}", p.scores_root()))
            .into();
    }
    Tabs::new(scenes.iter().map(|s| {
        TimeSeriesView::new(format!("{}: {s}", p.run))
            .with_origin(format!("/{}/{}", p.scores_root(), super::layout::sanitize(s)))
            .into()
    }))
    .into()
}

/// One run: the 3D view beside the score and count plots, the event log below.
pub fn replay(p: &Paths, scenes: &[String]) -> Blueprint {
    Blueprint::new(
        Vertical::new([
            Horizontal::new([
                Spatial3DView::new(format!("{}: 3D", p.run)).with_origin(format!("/{}", p.world())).into(),
                Vertical::new([
                    scores(p, scenes),
                    TimeSeriesView::new("counts per frame").with_origin(format!("/{}", p.stats_root())).into(),
                ])
                .with_row_shares([3.0, 2.0])
                .into(),
            ])
            .with_column_shares([3.0, 2.0])
            .into(),
            TextLogView::new("events").with_origin(format!("/{}", p.events())).into(),
        ])
        .with_row_shares([4.0, 1.2]),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_timeline("frame"))
}

/// Two runs side by side: 3D over scores for each, then events and the difference series.
pub fn compare(a: &Paths, b: &Paths, scenes: &[String]) -> Blueprint {
    let column = |p: &Paths| {
        Vertical::new([
            Spatial3DView::new(format!("{}: 3D", p.run)).with_origin(format!("/{}", p.world())).into(),
            scores(p, scenes),
        ])
        .with_row_shares([3.0, 2.0])
        .into()
    };
    Blueprint::new(
        Vertical::new([
            Horizontal::new([column(a), column(b)]).into(),
            Tabs::new([
                TimeSeriesView::new("where the outputs differ").with_origin("/diff").into(),
                TextLogView::new("events")
                    .with_contents([format!("/{}", a.events()), format!("/{}", b.events())])
                    .into(),
                TimeSeriesView::new(format!("{}: counts", a.run)).with_origin(format!("/{}", a.stats_root())).into(),
                TimeSeriesView::new(format!("{}: counts", b.run)).with_origin(format!("/{}", b.stats_root())).into(),
            ])
            .into(),
        ])
        .with_row_shares([4.0, 1.4]),
    )
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_timeline("frame"))
}

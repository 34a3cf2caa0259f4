#pragma once
// What `papilio run` tells the live panel before the loop starts (docs/panel.md): the sculpture's
// joints, buses and keypoints, the wing mesh the aerodynamics uses, and the controls it starts with.
#include <optional>

#include "papilio/app/config/settings.hpp"
#include "papilio/flight/model.hpp"
#include "papilio/panel/rpc.hpp"

namespace papilio::app {

/// The run's `info` and `mesh`: from the settings and the model's own wings.
panel::PanelModel panel_model(const Settings& settings, const flight::FlightModel& model, bool lockstep);

/// The controls the run starts with: its manual speed (empty: the model's own), its tempo and the
/// configured gains.
panel::PanelControls panel_controls(const Settings& settings, std::optional<double> speed, double tempo);

}  // namespace papilio::app

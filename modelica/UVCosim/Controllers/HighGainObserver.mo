within UVCosim.Controllers;
block HighGainObserver "High-gain state observer of the conventional scheme, eq. (57), D11 (FMU HighGainObserver)"
  extends UVCosim.Data.HighGainObserverData;
  parameter UVCosim.Data.ControllerVehicleData vehicle "vehicle matrices (D1), those the FMU carries";

  UVCosim.Interfaces.RealInput eta_meas[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "measured pose";
  UVCosim.Interfaces.RealInput u[8](each unit = "N") "applied thruster forces";
  UVCosim.Interfaces.RealInput F_hat[6](unit = {"m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"}) "J(eta_meas) M^-1 Wc Phi(nu_hat) from the conventional controller (D11)";
  UVCosim.Interfaces.RealOutput x1_hat[6](unit = {"m", "m", "m", "rad", "rad", "rad"}) "estimate of eta";
  UVCosim.Interfaces.RealOutput x2_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "estimate of x2 = eta_dot - T1 eta (= eta_dot for T1 = 0)";
  UVCosim.Interfaces.RealOutput eta_dot_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "velocity estimate x2_hat + T1 x1_hat";
  UVCosim.Interfaces.RealOutput nu_hat[6](unit = {"m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"}) "body velocity estimate J(eta_meas)^-1 eta_dot_hat";

protected
  parameter Real MinvB[6, 8] = if vehicle_model == UVCosim.Types.VehicleModel.truth then vehicle.MinvB_truth else vehicle.MinvB_nominal "M^-1 B (D1)";
  Real delta_1[6] "eta_meas - x1_hat";

initial equation
  // as D2, from the start parameter (issue 24): x1_hat = x1_hat0 (= eta_meas(t0) when the plant starts
  // there), x2_hat = -T1 x1_hat0 (= 0 for T1 = 0); no input is read at t0
  x1_hat = x1_hat0;
  x2_hat = -T1 .* x1_hat0;

equation
  assert(min(T1) >= 0 and min(L1) > 0 and min(T1 .* L1 + L2) > 0,
    "HighGainObserver: need T1 >= 0, L1 > 0 and T1 L1 + L2 > 0 on every DOF (s^2 + L1 s + (T1 L1 + L2) Hurwitz, (57))");
  delta_1 = eta_meas - x1_hat;
  // (57), D11
  der(x1_hat) = T1 .* x1_hat + x2_hat + L1 .* delta_1;
  der(x2_hat) = -T1 .* T1 .* x1_hat - T1 .* x2_hat + F_hat + UVCosim.Functions.kinematics(eta_meas, MinvB * u) + L2 .* delta_1;
  eta_dot_hat = x2_hat + T1 .* x1_hat;
  nu_hat = UVCosim.Functions.bodyVelocity(eta_meas, eta_dot_hat);
  annotation(Documentation(info = "<html>
<p>Per DOF: dx1_hat/dt = T1 x1_hat + x2_hat + L1 Delta1, dx2_hat/dt = -T1^2 x1_hat - T1 x2_hat + F_hat
+ E(eta_meas) u + L2 Delta1 (57), D11; paper gains L1 = 100, L2 = 2000 (error poles -27.6, -72.4,
typo 41). Python slave: uvcosim.controllers.high_gain_observer.HighGainObserver.</p>
</html>"));
end HighGainObserver;

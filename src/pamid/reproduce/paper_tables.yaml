# Every number of Tables 4-12 of C.-J. Lin, T.-Y. Sie, W.-L. Chu, H.-T. Yau and C.-H. Ding,
# "Tracking Control of Pneumatic Artificial Muscle-Activated Robot Arm Based on Sliding-Mode
# Control", Actuators 2021, 10(3), 66, doi:10.3390/act10030066 (CC BY 4.0), that
# `pamid reproduce` compares against, plus the abstract's largest contour error.
#
# id: the key under which reproduce stores pamid's value for the same row
# source: arm (measured on the real arm, or identified from data measured on it) or
#         simulation (the paper's own simulation); setting: a condition of an experiment
#         (the paper's, applied by reproduce as given)
# Table 11 repeats Table 10's numbers in the original; both are carried as printed.
rows:
  # Table 4: GA optimum of the model, identified from measurements on the arm
  - {id: t4.J_S, table: 4, row: J_S, quantity: optimum, unit: kg mm^2, value: 15960.7, source: arm}
  - {id: t4.J_L, table: 4, row: J_L, quantity: optimum, unit: kg mm^2, value: 267077, source: arm}
  - {id: t4.B, table: 4, row: B, quantity: optimum, unit: kg mm^2/s, value: 7042.55, source: arm}
  - {id: t4.L0, table: 4, row: L0, quantity: optimum, unit: mm, value: 252.446, source: arm}
  - {id: t4.D, table: 4, row: D, quantity: optimum, unit: mm, value: 35.406, source: arm}
  - {id: t4.b, table: 4, row: b, quantity: optimum, unit: mm, value: 385.02, source: arm}
  - {id: t4.Cf, table: 4, row: Cf, quantity: optimum, unit: "-", value: 0.0889213, source: arm}
  - {id: t4.Cr, table: 4, row: Cr, quantity: optimum, unit: "-", value: 0.538054, source: arm}
  - {id: t4.Gain, table: 4, row: Gain, quantity: optimum, unit: "-", value: 0.988137, source: arm}
  # Table 5: HOSMC gains by the GA in simulation (+-0.22 rad sine), and the simulated RMSEs (text)
  - {id: t5.lambda, table: 5, row: lambda, quantity: optimum, unit: 1/s, value: 17.6953, source: simulation}
  - {id: t5.G, table: 5, row: G, quantity: optimum, unit: rad/s^3, value: 384.302, source: simulation}
  - {id: t5.phi, table: 5, row: phi, quantity: optimum, unit: rad/s^2, value: 776.93, source: simulation}
  - {id: t5.short.rmse, table: 5, row: "theta2 = 0 (short)", quantity: RMSE, unit: deg, value: 0.0207, source: simulation}
  - {id: t5.long.rmse, table: 5, row: "theta2 = 180 deg (long)", quantity: RMSE, unit: deg, value: 0.1318, source: simulation}
  # Table 6: HOSMC lambda 12.5, G 150, phi 0 on a +-10 deg sine
  - {id: t6.20ms.max, table: 6, row: Ts 20 ms, quantity: max error, unit: deg, value: 2.089, source: arm}
  - {id: t6.20ms.rmse, table: 6, row: Ts 20 ms, quantity: RMSE, unit: deg, value: 0.51468, source: arm}
  - {id: t6.10ms.max, table: 6, row: Ts 10 ms, quantity: max error, unit: deg, value: 0.402, source: arm}
  - {id: t6.10ms.rmse, table: 6, row: Ts 10 ms, quantity: RMSE, unit: deg, value: 0.12895, source: arm}
  # Table 7: settings of the fixed-inertia experiments (section 3.1.2)
  - {id: t7.J_S, table: 7, row: J_S, quantity: setting, unit: kg mm^2, value: 36000, source: setting}
  - {id: t7.J_L, table: 7, row: J_L, quantity: setting, unit: kg mm^2, value: 276077, source: setting}
  - {id: t7.hosmc.lambda, table: 7, row: HOSMC lambda, quantity: gain, unit: 1/s, value: 34.1913, source: setting}
  - {id: t7.hosmc.G, table: 7, row: HOSMC G, quantity: gain, unit: rad/s^3, value: 897.268, source: setting}
  - {id: t7.hosmc.phi, table: 7, row: HOSMC phi, quantity: gain, unit: rad/s^2, value: 500, source: setting}
  - {id: t7.pid.kp, table: 7, row: PID kp, quantity: gain, unit: unstated, value: 200, source: setting}
  - {id: t7.pid.Ti, table: 7, row: PID Ti, quantity: gain, unit: unstated, value: 0.03, source: setting}
  - {id: t7.pid.Td, table: 7, row: PID Td, quantity: gain, unit: unstated, value: 10000, source: setting}
  # Table 8: +-10 deg sine at J_S (short) and J_L (long), Table 7's gains
  - {id: t8.hosmc.short.max, table: 8, row: HOSMC short, quantity: max error, unit: deg, value: 0.448, source: arm}
  - {id: t8.hosmc.short.rmse, table: 8, row: HOSMC short, quantity: RMSE, unit: deg, value: 0.11126, source: arm}
  - {id: t8.hosmc.long.max, table: 8, row: HOSMC long, quantity: max error, unit: deg, value: 0.381, source: arm}
  - {id: t8.hosmc.long.rmse, table: 8, row: HOSMC long, quantity: RMSE, unit: deg, value: 0.090299, source: arm}
  - {id: t8.pid.short.max, table: 8, row: PID short, quantity: max error, unit: deg, value: 0.523, source: arm}
  - {id: t8.pid.short.rmse, table: 8, row: PID short, quantity: RMSE, unit: deg, value: 0.25232, source: arm}
  - {id: t8.pid.long.max, table: 8, row: PID long, quantity: max error, unit: deg, value: 0.706, source: arm}
  - {id: t8.pid.long.rmse, table: 8, row: PID long, quantity: RMSE, unit: deg, value: 0.289, source: arm}
  # Table 9: theta1 controllers of the circle (HOSMC and PID as Table 7); theta2 PID from section 3.2.1
  - {id: t9.smc2.C1, table: 9, row: 2-SMC C1, quantity: gain, unit: 1/s, value: 20, source: setting}
  - {id: t9.smc2.C2, table: 9, row: 2-SMC C2, quantity: gain, unit: 1/s^2, value: 5000, source: setting}
  - {id: t9.smc2.G, table: 9, row: 2-SMC G, quantity: gain, unit: rad/s^3, value: 7000, source: setting}
  - {id: t9.smc2.phi, table: 9, row: 2-SMC phi, quantity: gain, unit: rad/s^2, value: 420, source: setting}
  - {id: t9.tsmc.alpha1, table: 9, row: TSMC alpha1, quantity: gain, unit: "-", value: 2.02915, source: setting}
  - {id: t9.tsmc.alpha2, table: 9, row: TSMC alpha2, quantity: gain, unit: "-", value: 1.00049, source: setting}
  - {id: t9.tsmc.beta1, table: 9, row: TSMC beta1, quantity: gain, unit: unstated, value: 4878.4087, source: setting}
  - {id: t9.tsmc.beta2, table: 9, row: TSMC beta2, quantity: gain, unit: unstated, value: 64.267, source: setting}
  - {id: t9.tsmc.phi, table: 9, row: TSMC phi, quantity: gain, unit: rad/s^2, value: 6.227, source: setting}
  - {id: t9.tsmc.G, table: 9, row: TSMC G, quantity: gain, unit: rad/s^3, value: 1100.75, source: setting}
  - {id: t9.theta2.P, table: 9, row: theta2 PID P, quantity: gain, unit: bar/deg, value: 3, source: setting}
  - {id: t9.theta2.I, table: 9, row: theta2 PID I, quantity: gain, unit: bar/(deg s), value: 0.12, source: setting}
  - {id: t9.theta2.D, table: 9, row: theta2 PID D, quantity: gain, unit: bar s/deg, value: 0.04, source: setting}
  # Table 10: 100 mm circle, zero load (theta2 PID / theta1 controller)
  - {id: t10.hosmc.theta1.max, table: 10, row: PID/HOSMC theta1, quantity: max error, unit: deg, value: 0.524, source: arm}
  - {id: t10.hosmc.theta1.rmse, table: 10, row: PID/HOSMC theta1, quantity: RMSE, unit: deg, value: 0.14781, source: arm}
  - {id: t10.hosmc.contour.max, table: 10, row: PID/HOSMC contour, quantity: max error, unit: mm, value: 10.2528, source: arm}
  - {id: t10.hosmc.contour.rmse, table: 10, row: PID/HOSMC contour, quantity: RMSE, unit: mm, value: 3.6808, source: arm}
  - {id: t10.pid.theta1.max, table: 10, row: PID/PID theta1, quantity: max error, unit: deg, value: 0.768, source: arm}
  - {id: t10.pid.theta1.rmse, table: 10, row: PID/PID theta1, quantity: RMSE, unit: deg, value: 0.30876, source: arm}
  - {id: t10.pid.contour.max, table: 10, row: PID/PID contour, quantity: max error, unit: mm, value: 10.0909, source: arm}
  - {id: t10.pid.contour.rmse, table: 10, row: PID/PID contour, quantity: RMSE, unit: mm, value: 2.9096, source: arm}
  # Table 11: the same circle with 0.91 kg (as printed: Table 10's numbers)
  - {id: t11.hosmc.theta1.max, table: 11, row: PID/HOSMC theta1, quantity: max error, unit: deg, value: 0.524, source: arm}
  - {id: t11.hosmc.theta1.rmse, table: 11, row: PID/HOSMC theta1, quantity: RMSE, unit: deg, value: 0.14781, source: arm}
  - {id: t11.hosmc.contour.max, table: 11, row: PID/HOSMC contour, quantity: max error, unit: mm, value: 10.2528, source: arm}
  - {id: t11.hosmc.contour.rmse, table: 11, row: PID/HOSMC contour, quantity: RMSE, unit: mm, value: 3.6808, source: arm}
  - {id: t11.pid.theta1.max, table: 11, row: PID/PID theta1, quantity: max error, unit: deg, value: 0.768, source: arm}
  - {id: t11.pid.theta1.rmse, table: 11, row: PID/PID theta1, quantity: RMSE, unit: deg, value: 0.30876, source: arm}
  - {id: t11.pid.contour.max, table: 11, row: PID/PID contour, quantity: max error, unit: mm, value: 10.0909, source: arm}
  - {id: t11.pid.contour.rmse, table: 11, row: PID/PID contour, quantity: RMSE, unit: mm, value: 2.9096, source: arm}
  # Table 12: theta1 rotation at theta2 = 180 deg with 0.91 kg
  - {id: t12.hosmc.max, table: 12, row: HOSMC, quantity: max error, unit: deg, value: 0.399, source: arm}
  - {id: t12.hosmc.rmse, table: 12, row: HOSMC, quantity: RMSE, unit: deg, value: 0.10167, source: arm}
  - {id: t12.pid.max, table: 12, row: PID, quantity: max error, unit: deg, value: 4.086, source: arm}
  - {id: t12.pid.rmse, table: 12, row: PID, quantity: RMSE, unit: deg, value: 1.6673, source: arm}
  # the abstract: the largest contour error of theta-axis control at zero or low load (HOSMC)
  - {id: abstract.contour.max, table: abstract, row: HOSMC circle, quantity: max error, unit: mm, value: 11.3035, source: arm}

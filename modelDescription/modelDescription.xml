<?xml version="1.0" encoding="UTF-8"?>
<!-- The one place the variables of the FMU are declared. build.rs reads this file,
     generates the variable table the code matches on and the FMI 3.0 model description,
     and fails the build on any inconsistency; the packager copies it into the FMU unchanged. -->
<fmiModelDescription fmiVersion="2.0" modelName="ShellConveyor"
  guid="{32f9fadb-9c76-4041-a0ca-15cf414c0cb3}"
  description="Hydraulic drive of a shell conveyor with a Maltese cross (Geneva drive), 1-DOF and 2-DOF models"
  version="0.3.0" author="The ShellConveyor FMU authors" copyright="Copyright (c) 2026 The ShellConveyor FMU authors"
  license="MIT License; see documentation/licenses/LICENSE.txt" generationTool="shell_conveyor" variableNamingConvention="flat" numberOfEventIndicators="2">
  <ModelExchange modelIdentifier="ShellConveyor" needsExecutionTool="false"
    completedIntegratorStepNotNeeded="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="ShellConveyor" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="1"
    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000.0"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="1/rad"><BaseUnit rad="-1"/></Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000.0"/>
    </Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m/rad"><BaseUnit m="1" rad="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="kg.m2/rad"><BaseUnit kg="1" m="2" rad="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m/rad"><BaseUnit kg="1" m="2" s="-2" rad="-1"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="W">
      <BaseUnit kg="1" m="2" s="-3"/>
      <DisplayUnit name="kW" factor="0.001"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
      <DisplayUnit name="MPa" factor="1e-06"/>
      <DisplayUnit name="bar" factor="1e-05"/>
    </Unit>
    <Unit name="Pa/s">
      <BaseUnit kg="1" m="-1" s="-3"/>
      <DisplayUnit name="MPa/s" factor="1e-06"/>
    </Unit>
    <Unit name="m3">
      <BaseUnit m="3"/>
      <DisplayUnit name="cm3" factor="1000000.0"/>
    </Unit>
    <Unit name="m3/s">
      <BaseUnit m="3" s="-1"/>
      <DisplayUnit name="L/min" factor="60000.0"/>
    </Unit>
    <Unit name="m3/Pa"><BaseUnit kg="-1" m="4" s="2"/></Unit>
    <Unit name="m3/(s.Pa)"><BaseUnit kg="-1" m="4" s="1"/></Unit>
    <Unit name="Pa.s2/m6"><BaseUnit kg="1" m="-7"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Engagement edges, valve kinks and other events"/>
    <Category name="logStatusWarning" description="Warnings such as a clamped valve command"/>
    <Category name="logStatusError" description="Errors: bad calls, bad arguments, invalid parameters, solver failures"/>
    <Category name="logSolverStatistics" description="Debug: integrator statistics after each communication step"/>
    <Category name="logStatusDiscard" description="Discards: a step or derivative the FMU cannot give, a status kind it does not provide"/>
    <Category name="logStatusFatal" description="Fatal: an internal error; the instance cannot be used any more"/>
    <Category name="logAll" description="All of the categories above"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="4" stepSize="1e-3" tolerance="1e-6"/>
  <VendorAnnotations>
    <!-- The variables that are the event indicators, in their order (FMI 3.0
         ModelStructure/EventIndicator of the generated FMI 3.0 description). -->
    <Tool name="shell_conveyor">
      <EventIndicators xmlns="urn:shell-conveyor:event-indicators">
        <EventIndicator valueReference="421"/>
        <EventIndicator valueReference="422"/>
      </EventIndicators>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="dof" valueReference="1" causality="parameter" variability="fixed" initial="exact"
      description="Model variant: 1 = rigid drive (1-DOF), 2 = flexible shaft behind the cross (2-DOF)">
      <Integer start="1" min="1" max="2"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="V_G" valueReference="2" causality="parameter" variability="fixed" initial="exact"
      description="Geometric displacement of the hydraulic motor per revolution">
      <Real unit="m3" displayUnit="cm3" start="32e-6" min="0"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="b_D" valueReference="3" causality="parameter" variability="fixed" initial="exact"
      description="Viscous damping of the drive, reduced to the motor shaft">
      <Real unit="N.m.s/rad" start="0.036" min="0"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="C1" valueReference="4" causality="parameter" variability="fixed" initial="exact"
      description="Hydraulic capacity of the inlet line (distributor to motor)">
      <Real unit="m3/Pa" start="8e-12" min="0"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="C2" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Hydraulic capacity of the outlet line (motor to distributor)">
      <Real unit="m3/Pa" start="6e-12" min="0"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="Z1" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Leakage coefficient of the inlet line">
      <Real unit="m3/(s.Pa)" start="1e-12" min="0"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="Z2" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="Leakage coefficient of the outlet line">
      <Real unit="m3/(s.Pa)" start="1e-12" min="0"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="p0" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="Tank (return) pressure">
      <Real unit="Pa" displayUnit="MPa" start="0.6e6" min="0"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="pG_mean" valueReference="9" causality="input" variability="continuous"
      description="Set pressure of the source (Fig. 23); the ripple pG_amp*sin(pG_omega*t) rides on it; must exceed pG_amp">
      <Real unit="Pa" displayUnit="MPa" start="4.6e6" min="0"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="pG_amp" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="Amplitude of the supply pressure ripple">
      <Real unit="Pa" displayUnit="MPa" start="5e3" min="0"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="pG_omega" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="Angular frequency of the supply pressure ripple (30*pi)">
      <Real unit="rad/s" start="94.24777960769379" min="0"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="R1_closed" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="Inlet resistance of the distributor at opening 0">
      <Real unit="Pa.s2/m6" start="2.8e13" min="0"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="R1_open" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="Inlet resistance of the distributor at opening 1">
      <Real unit="Pa.s2/m6" start="9.3e12" min="0"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="R2_closed" valueReference="14" causality="parameter" variability="fixed" initial="exact"
      description="Outlet resistance of the distributor at opening 0">
      <Real unit="Pa.s2/m6" start="17.35e12" min="0"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="R2_open" valueReference="15" causality="parameter" variability="fixed" initial="exact"
      description="Outlet resistance of the distributor at opening 1">
      <Real unit="Pa.s2/m6" start="2.45e12" min="0"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="t_open" valueReference="16" causality="parameter" variability="fixed" initial="exact"
      description="Time the distributor spool needs to travel from opening 0 to 1 (and back)">
      <Real unit="s" start="0.04" min="0"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="dp_lam" valueReference="17" causality="parameter" variability="fixed" initial="exact"
      description="Half-width of the laminar band that regularises the orifice square root">
      <Real unit="Pa" start="1e3" min="0"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="G_cav" valueReference="18" causality="parameter" variability="fixed" initial="exact"
      description="Conductance of the anti-cavitation inflow from the tank below 0 Pa">
      <Real unit="m3/(s.Pa)" start="1e-8" min="0"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="n_slots" valueReference="19" causality="parameter" variability="fixed" initial="exact"
      description="Number of slots of the Maltese cross">
      <Integer start="6" min="3"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="n_rollers" valueReference="20" causality="parameter" variability="fixed" initial="exact"
      description="Number of rollers on the driver of the Maltese cross">
      <Integer start="2" min="1"/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="alpha0" valueReference="21" causality="parameter" variability="fixed" initial="exact"
      description="Driver angle at phi1 = 0 (default: a roller just enters its slot)">
      <Real unit="rad" displayUnit="deg" start="-1.0471975511965976"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="i13" valueReference="22" causality="parameter" variability="fixed" initial="exact"
      description="Gear ratio from the motor shaft to the driver (driver turns per motor turn)">
      <Real unit="1" start="0.00625" min="0"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="i_out" valueReference="23" causality="parameter" variability="fixed" initial="exact"
      description="Chain-wheel turns per turn of the cross">
      <Real unit="1" start="2" min="0"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="r10" valueReference="24" causality="parameter" variability="fixed" initial="exact"
      description="Pitch radius of the chain wheel">
      <Real unit="m" start="0.09" min="0"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="I_M1" valueReference="25" causality="parameter" variability="fixed" initial="exact"
      description="Inertia of everything up to the driver, reduced to the motor shaft">
      <Real unit="kg.m2" start="0.00327" min="0"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="I_a" valueReference="26" causality="parameter" variability="fixed" initial="exact"
      description="Inertia between cross and flexible shaft, reduced to the motor shaft at i3 = 1 (2-DOF)">
      <Real unit="kg.m2" start="0" min="0"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="I_gears2" valueReference="27" causality="parameter" variability="fixed" initial="exact"
      description="Inertia of the gears behind the cross, reduced to the motor shaft at i3 = 1">
      <Real unit="kg.m2" start="0" min="0"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="m_conveyor" valueReference="28" causality="parameter" variability="fixed" initial="exact"
      description="Mass of chain, beds and shells">
      <Real unit="kg" start="147.75" min="0"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="F_N" valueReference="29" causality="input" variability="continuous"
      description="Normal force in the conveyor guides, from the weight and the vehicle's inclination and vertical acceleration; F_N &lt; 0 is clamped to 0 with a warning">
      <Real unit="N" start="1471.5" min="0"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="f" valueReference="30" causality="parameter" variability="fixed" initial="exact"
      description="Friction coefficient in the conveyor guides">
      <Real unit="1" start="0.06795786612300374" min="0"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="v_eps" valueReference="31" causality="parameter" variability="fixed" initial="exact"
      description="Velocity scale of the regularised friction sign tanh(v/v_eps)">
      <Real unit="m/s" start="1e-4" min="0"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="k_t" valueReference="32" causality="parameter" variability="fixed" initial="exact"
      description="Torsional stiffness of the flexible shaft, reduced to the motor shaft (2-DOF)">
      <Real unit="N.m/rad" start="58000" min="0"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="b_t" valueReference="33" causality="parameter" variability="fixed" initial="exact"
      description="Damping of the flexible shaft, reduced to the motor shaft (2-DOF)">
      <Real unit="N.m.s/rad" start="96" min="0"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="mu" valueReference="101" causality="calculatedParameter" variability="fixed" initial="calculated"
      description="Centre distance over roller crank radius of the cross, 1/sin(pi/n_slots)">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="i_const" valueReference="102" causality="calculatedParameter" variability="fixed" initial="calculated"
      description="Conveyor travel per motor radian at i3 = 1, i13*i_out*r10">
      <Real unit="m/rad"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="I_M2" valueReference="103" causality="calculatedParameter" variability="fixed" initial="calculated"
      description="Inertia behind the cross reduced to the motor shaft at i3 = 1, m_conveyor*i_const^2 + I_gears2">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="x_step" valueReference="104" causality="calculatedParameter" variability="fixed" initial="calculated"
      description="Conveyor travel per roller pass (one bed pitch), i_const/i13*2*pi/n_slots">
      <Real unit="m" displayUnit="mm"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="F_f" valueReference="105" causality="output" variability="continuous" initial="calculated"
      description="Friction force in the conveyor guides, f*F_N (follows the input F_N)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="valve_command" valueReference="201" causality="input" variability="discrete"
      description="Reversible 4/3 distributor: 1 forward fully open, -1 backward fully open, 0 centre (supply blocked, lines to tank); the spool follows at the rate 1/t_open; outside [-1, 1] clamped with a warning">
      <Real unit="1" start="1" min="-1" max="1"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="x_conv" valueReference="301" causality="output" variability="continuous" initial="calculated"
      description="Conveyor displacement">
      <Real unit="m" displayUnit="mm"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="v_conv" valueReference="302" causality="output" variability="continuous" initial="calculated"
      description="Conveyor velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="a_conv" valueReference="303" causality="output" variability="continuous" initial="calculated"
      description="Conveyor acceleration">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="phi1" valueReference="304" causality="output" variability="continuous" initial="calculated"
      description="Motor shaft angle">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="omega1" valueReference="305" causality="output" variability="continuous" initial="calculated"
      description="Motor shaft speed">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="alpha" valueReference="306" causality="output" variability="continuous" initial="calculated"
      description="Driver angle relative to the roller nearest to its slot">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="beta" valueReference="307" causality="output" variability="continuous" initial="calculated"
      description="Cross angle, continuous over passes, positive in the driver's sense">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="i3" valueReference="308" causality="output" variability="continuous" initial="calculated"
      description="Transmission ratio of the Maltese cross, dbeta/dalpha (0 in the dwell)">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 48 -->
    <ScalarVariable name="di3_dalpha" valueReference="309" causality="output" variability="continuous" initial="calculated"
      description="Derivative of the transmission ratio with respect to the driver angle">
      <Real unit="1/rad"/>
    </ScalarVariable>
    <!-- 49 -->
    <ScalarVariable name="I_M" valueReference="310" causality="output" variability="continuous" initial="calculated"
      description="Reduced inertia at the motor shaft (1-DOF: I_M1 + i3^2*I_M2; 2-DOF: I_1)">
      <Real unit="kg.m2"/>
    </ScalarVariable>
    <!-- 50 -->
    <ScalarVariable name="dI_M_dphi1" valueReference="311" causality="output" variability="continuous" initial="calculated"
      description="Derivative of the reduced inertia with respect to the motor angle">
      <Real unit="kg.m2/rad"/>
    </ScalarVariable>
    <!-- 51 -->
    <ScalarVariable name="dir" valueReference="312" causality="output" variability="continuous" initial="calculated"
      description="Inertia-variation torque 0.5*omega1^2*dI_M/dphi1 (paper eq. 21)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 52 -->
    <ScalarVariable name="M_M" valueReference="313" causality="output" variability="continuous" initial="calculated"
      description="Hydraulic motor torque">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 53 -->
    <ScalarVariable name="M_Z" valueReference="314" causality="output" variability="continuous" initial="calculated"
      description="Guide friction torque (1-DOF: at the motor shaft, with i3; 2-DOF: on the conveyor side)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 54 -->
    <ScalarVariable name="M_D" valueReference="315" causality="output" variability="continuous" initial="calculated"
      description="Damping torque b_D*omega1">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 55 -->
    <ScalarVariable name="M_TORZ" valueReference="316" causality="output" variability="continuous" initial="calculated"
      description="Torque transmitted behind the cross, motor equivalent (2-DOF: flexible shaft torque)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 56 -->
    <ScalarVariable name="p1" valueReference="317" causality="output" variability="continuous" initial="calculated"
      description="Pressure in the inlet line">
      <Real unit="Pa" displayUnit="MPa"/>
    </ScalarVariable>
    <!-- 57 -->
    <ScalarVariable name="p2" valueReference="318" causality="output" variability="continuous" initial="calculated"
      description="Pressure in the outlet line">
      <Real unit="Pa" displayUnit="MPa"/>
    </ScalarVariable>
    <!-- 58 -->
    <ScalarVariable name="Q1" valueReference="319" causality="output" variability="continuous" initial="calculated"
      description="Flow through the distributor into the inlet line">
      <Real unit="m3/s" displayUnit="L/min"/>
    </ScalarVariable>
    <!-- 59 -->
    <ScalarVariable name="Q2" valueReference="320" causality="output" variability="continuous" initial="calculated"
      description="Flow through the distributor out of the outlet line to the tank">
      <Real unit="m3/s" displayUnit="L/min"/>
    </ScalarVariable>
    <!-- 60 -->
    <ScalarVariable name="pG" valueReference="321" causality="output" variability="continuous" initial="calculated"
      description="Supply pressure">
      <Real unit="Pa" displayUnit="MPa"/>
    </ScalarVariable>
    <!-- 61 -->
    <ScalarVariable name="R1" valueReference="322" causality="output" variability="continuous" initial="calculated"
      description="Inlet resistance of the distributor">
      <Real unit="Pa.s2/m6"/>
    </ScalarVariable>
    <!-- 62 -->
    <ScalarVariable name="R2" valueReference="323" causality="output" variability="continuous" initial="calculated"
      description="Outlet resistance of the distributor">
      <Real unit="Pa.s2/m6"/>
    </ScalarVariable>
    <!-- 63 -->
    <ScalarVariable name="valve_opening" valueReference="324" causality="output" variability="continuous" initial="calculated"
      description="Spool opening u of the distributor (0 centre, 1 fully open forward, -1 fully open backward)">
      <Real unit="1" reinit="true"/>
    </ScalarVariable>
    <!-- 64 -->
    <ScalarVariable name="P_M" valueReference="325" causality="output" variability="continuous" initial="calculated"
      description="Hydraulic motor power M_M*omega1">
      <Real unit="W" displayUnit="kW"/>
    </ScalarVariable>
    <!-- 65 -->
    <ScalarVariable name="engaged" valueReference="326" causality="output" variability="discrete" initial="calculated"
      description="True while a roller is in a slot of the cross (the conveyor moves)">
      <Boolean/>
    </ScalarVariable>
    <!-- 66 -->
    <ScalarVariable name="passes" valueReference="327" causality="output" variability="discrete" initial="calculated"
      description="Net roller passes since the start: +1 when a forward pass ends (the roller leaves its slot), -1 when a backward pass starts (the roller enters its slot); so it changes at the end of a forward pass but at the start of a backward one. While locked it equals bed; to stop on a bed use locked and bed">
      <Integer/>
    </ScalarVariable>
    <!-- 67 -->
    <ScalarVariable name="i_hand" valueReference="34" causality="parameter" variability="fixed" initial="exact"
      description="Gearing of the emergency hand crank, omega1/omega_hand">
      <Real unit="1" start="4" min="0"/>
    </ScalarVariable>
    <!-- 68 -->
    <ScalarVariable name="Q_G_max" valueReference="202" causality="input" variability="continuous"
      description="Flow limit of the source (Fig. 23): the most it delivers through the valve; the start value 1 m3/s is no limit in practice">
      <Real unit="m3/s" displayUnit="L/min" start="1.0" min="0"/>
    </ScalarVariable>
    <!-- 69 -->
    <ScalarVariable name="M_hand" valueReference="203" causality="input" variability="continuous"
      description="Torque the crew applies at the emergency hand crank (positive drives forwards); acts on the motor shaft as M_hand/i_hand">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 70 -->
    <ScalarVariable name="Q_G" valueReference="328" causality="output" variability="continuous" initial="calculated"
      description="Flow the source delivers through the distributor (Q1 forward, -Q2 backward, 0 in the centre), without the anti-cavitation inflow">
      <Real unit="m3/s" displayUnit="L/min"/>
    </ScalarVariable>
    <!-- 71 -->
    <ScalarVariable name="omega_hand" valueReference="329" causality="output" variability="continuous" initial="calculated"
      description="Speed of the hand crank, omega1/i_hand (the paper's omega6)">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- 72 -->
    <ScalarVariable name="P_hand" valueReference="330" causality="output" variability="continuous" initial="calculated"
      description="Power the crew puts in at the crank, M_hand*omega_hand">
      <Real unit="W"/>
    </ScalarVariable>
    <!-- 73 -->
    <ScalarVariable name="shaft_twist" valueReference="401" causality="local" variability="continuous" initial="calculated"
      description="Twist of the flexible shaft behind the cross in motor coordinates, s(phi1) - psi (2-DOF; 0 with dof = 1)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 74 -->
    <ScalarVariable name="shaft_twist_rate" valueReference="402" causality="local" variability="continuous" initial="calculated"
      description="Rate of the shaft twist, i3*omega1 - dpsi/dt (2-DOF; 0 with dof = 1)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 75 -->
    <ScalarVariable name="der(phi1)" valueReference="410" causality="local" variability="continuous" initial="calculated"
      description="Rate of the motor shaft angle (= omega1)">
      <Real unit="rad/s" derivative="43"/>
    </ScalarVariable>
    <!-- 76 -->
    <ScalarVariable name="der(omega1)" valueReference="411" causality="local" variability="continuous" initial="calculated"
      description="Angular acceleration of the motor shaft">
      <Real unit="rad/s2" derivative="44"/>
    </ScalarVariable>
    <!-- 77 -->
    <ScalarVariable name="der(p1)" valueReference="412" causality="local" variability="continuous" initial="calculated"
      description="Rate of the inlet-line pressure">
      <Real unit="Pa/s" derivative="56"/>
    </ScalarVariable>
    <!-- 78 -->
    <ScalarVariable name="der(p2)" valueReference="413" causality="local" variability="continuous" initial="calculated"
      description="Rate of the outlet-line pressure">
      <Real unit="Pa/s" derivative="57"/>
    </ScalarVariable>
    <!-- 79 -->
    <ScalarVariable name="der(shaft_twist)" valueReference="414" causality="local" variability="continuous" initial="calculated"
      description="Rate of the shaft twist (= shaft_twist_rate; 0 with dof = 1)">
      <Real unit="rad/s" derivative="73"/>
    </ScalarVariable>
    <!-- 80 -->
    <ScalarVariable name="der(shaft_twist_rate)" valueReference="415" causality="local" variability="continuous" initial="calculated"
      description="Rate of the shaft twist rate (0 with dof = 1)">
      <Real unit="rad/s2" derivative="74"/>
    </ScalarVariable>
    <!-- 81 -->
    <ScalarVariable name="der(valve_opening)" valueReference="416" causality="local" variability="continuous" initial="calculated"
      description="Rate of the spool opening: +-1/t_open while the spool moves, 0 at rest">
      <Real unit="1/s" derivative="63"/>
    </ScalarVariable>
    <!-- 82 -->
    <ScalarVariable name="zone_edge_lower" valueReference="421" causality="local" variability="continuous" initial="calculated"
      description="Event indicator: motor angle above the lower edge of the current zone of the cross, phi1 - edge (crosses 0 where a roller enters or leaves a slot)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 83 -->
    <ScalarVariable name="zone_edge_upper" valueReference="422" causality="local" variability="continuous" initial="calculated"
      description="Event indicator: motor angle below the upper edge of the current zone of the cross, edge - phi1 (crosses 0 where a roller enters or leaves a slot)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 84 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 85 -->
    <ScalarVariable name="locked" valueReference="331" causality="output" variability="discrete" initial="calculated"
      description="True while no roller is in a slot: the cross is locked and holds the conveyor on bed (false during a pass, and on a slot's edge as at the default start)">
      <Boolean/>
    </ScalarVariable>
    <!-- 86 -->
    <ScalarVariable name="bed" valueReference="332" causality="output" variability="discrete" initial="calculated"
      description="Bed at the rammer, 0 at the start, +1 per bed forwards; a bed has the same number whichever way it is reached (x_conv = bed*x_step while locked, with the default alpha0). During a pass it keeps the bed the conveyor left: it changes exactly when the cross locks on the next bed">
      <Integer/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="38" dependencies="29"/>
      <Unknown index="40" dependencies="43 73"/>
      <Unknown index="41" dependencies="43 44 74"/>
      <Unknown index="42" dependencies="29 43 44 56 57 69 73 74"/>
      <Unknown index="43" dependencies="43"/>
      <Unknown index="44" dependencies="44"/>
      <Unknown index="45" dependencies="43"/>
      <Unknown index="46" dependencies="43"/>
      <Unknown index="47" dependencies="43"/>
      <Unknown index="48" dependencies="43"/>
      <Unknown index="49" dependencies="43"/>
      <Unknown index="50" dependencies="43"/>
      <Unknown index="51" dependencies="43 44"/>
      <Unknown index="52" dependencies="56 57"/>
      <Unknown index="53" dependencies="29 43 44 74"/>
      <Unknown index="54" dependencies="44"/>
      <Unknown index="55" dependencies="29 43 44 56 57 69 73 74"/>
      <Unknown index="56" dependencies="56"/>
      <Unknown index="57" dependencies="57"/>
      <Unknown index="58" dependencies="9 56 63 68 84"/>
      <Unknown index="59" dependencies="9 57 63 68 84"/>
      <Unknown index="60" dependencies="9 84"/>
      <Unknown index="61" dependencies="63"/>
      <Unknown index="62" dependencies="63"/>
      <Unknown index="63" dependencies="63"/>
      <Unknown index="64" dependencies="44 56 57"/>
      <Unknown index="65" dependencies=""/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="70" dependencies="9 56 57 63 68 84"/>
      <Unknown index="71" dependencies="44"/>
      <Unknown index="72" dependencies="44 69"/>
      <Unknown index="85" dependencies=""/>
      <Unknown index="86" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="75" dependencies="44"/>
      <Unknown index="76" dependencies="29 43 44 56 57 69 73 74"/>
      <Unknown index="77" dependencies="9 44 56 63 68 84"/>
      <Unknown index="78" dependencies="9 44 57 63 68 84"/>
      <Unknown index="79" dependencies="74"/>
      <Unknown index="80" dependencies="29 43 44 56 57 69 73 74"/>
      <Unknown index="81" dependencies="39"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="34" dependencies="19"/>
      <Unknown index="35" dependencies="22 23 24"/>
      <Unknown index="36" dependencies="22 23 24 27 28"/>
      <Unknown index="37" dependencies="19 22 23 24"/>
      <Unknown index="38" dependencies="29 30"/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies="1 19 20 21 22 23 24 25 27 28 67 69"/>
      <Unknown index="43" dependencies=""/>
      <Unknown index="44" dependencies=""/>
      <Unknown index="45" dependencies="20 21"/>
      <Unknown index="46" dependencies="19 20 21"/>
      <Unknown index="47" dependencies="19 20 21"/>
      <Unknown index="48" dependencies="19 20 21"/>
      <Unknown index="49" dependencies="1 19 20 21 22 23 24 25 26 27 28"/>
      <Unknown index="50" dependencies="1 19 20 21 22 23 24 26 27 28"/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies="1 19 20 21 22 23 24 25 27 28 67 69"/>
      <Unknown index="56" dependencies=""/>
      <Unknown index="57" dependencies=""/>
      <Unknown index="58" dependencies="8 9 12 14 39 84"/>
      <Unknown index="59" dependencies="8 9 12 14 39 84"/>
      <Unknown index="60" dependencies="9 84"/>
      <Unknown index="61" dependencies="12"/>
      <Unknown index="62" dependencies="14"/>
      <Unknown index="63" dependencies=""/>
      <Unknown index="64" dependencies=""/>
      <Unknown index="65" dependencies="19 20 21"/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="70" dependencies="9 12 39 84"/>
      <Unknown index="71" dependencies=""/>
      <Unknown index="72" dependencies=""/>
      <Unknown index="73" dependencies=""/>
      <Unknown index="74" dependencies=""/>
      <Unknown index="75" dependencies=""/>
      <Unknown index="76" dependencies="1 19 20 21 22 23 24 25 26 27 28 67 69"/>
      <Unknown index="77" dependencies="4 8 9 12 14 18 39 84"/>
      <Unknown index="78" dependencies="5 8 9 12 14 18 39 84"/>
      <Unknown index="79" dependencies=""/>
      <Unknown index="80" dependencies="1 19 20 21 25 26 67 69"/>
      <Unknown index="81" dependencies="16 39"/>
      <Unknown index="85" dependencies="19 20 21"/>
      <Unknown index="86" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

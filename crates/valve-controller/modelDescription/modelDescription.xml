<?xml version="1.0" encoding="UTF-8"?>
<!-- The one place the variables of the controller are declared: build.rs generates the
     variable table from it; the packager copies it into the FMU unchanged. -->
<fmiModelDescription fmiVersion="2.0" modelName="ValveController"
  guid="{6b0e3c52-1d7a-4f0e-9a53-2c4f1d8e7a10}"
  description="Loading program of the shell conveyor: a sampled discrete controller of its valve command (stop-and-go, or bring a requested bed to the rammer)"
  version="0.2.0" author="The ShellConveyor FMU authors" copyright="Copyright (c) 2026 The ShellConveyor FMU authors"
  license="MIT License" generationTool="valve_controller" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="ValveController" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="each decision of the controller: a pass completed, a pause over, a bed reached"/>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logStatusError" description="errors: bad calls and bad values"/>
    <Category name="logStatusDiscard" description="status kinds that cannot be given"/>
    <Category name="logStatusFatal" description="internal errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="20.0" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="valve_command" valueReference="0" causality="output" variability="discrete" initial="calculated"
      description="valve command for the conveyor: +1 forwards, -1 backwards, 0 closed (the cross holds the conveyor on its bed)"><Real unit="1"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="bed" valueReference="1" causality="input" variability="discrete"
      description="the conveyor's bed at the rammer (its output bed)"><Integer start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="locked" valueReference="2" causality="input" variability="discrete"
      description="the cross holds the conveyor on a bed (the conveyor's output locked)"><Boolean start="true"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="bed_request" valueReference="3" causality="input" variability="discrete"
      description="program 2: the bed to bring to the rammer (on a chain of beds beds, its number modulo beds)"><Integer start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="program" valueReference="4" causality="parameter" variability="fixed"
      description="1: stop-and-go (n_passes passes in direction, a pause between them); 2: bed selection (drive to bed_request the shortest way, then hold)"><Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="n_passes" valueReference="5" causality="parameter" variability="fixed"
      description="program 1: number of passes"><Integer start="3" min="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="pause" valueReference="6" causality="parameter" variability="fixed"
      description="program 1: pause on a bed between two passes"><Real start="2.0" unit="s" min="0.0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="direction" valueReference="7" causality="parameter" variability="fixed"
      description="program 1: +1 forwards, -1 backwards"><Integer start="1" min="-1" max="1"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="beds" valueReference="8" causality="parameter" variability="fixed"
      description="program 2: beds on the chain loop (0: an open chain, driven straight to bed_request)"><Integer start="0" min="0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="sample_period" valueReference="9" causality="parameter" variability="fixed"
      description="the controller samples its inputs every sample_period from the start time"><Real start="0.001" unit="s" min="1e-9"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="passes_done" valueReference="10" causality="output" variability="discrete" initial="calculated"
      description="program 1: passes completed (locked on a new bed)"><Integer/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="target_bed" valueReference="11" causality="output" variability="discrete" initial="calculated"
      description="the bed the controller drives to or holds"><Integer/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="stage" valueReference="12" causality="output" variability="discrete" initial="calculated"
      description="0: driving, 1: pausing, 2: resting (program 1: done; program 2: holding the requested bed)"><Integer/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="time" valueReference="13" causality="independent" variability="continuous"
      description="simulation time: the last communication point"><Real unit="s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies="2 3 4 5 6 7 8 9 10"/>
      <Unknown index="11" dependencies="2 3 4 5 6 7 8 9 10"/>
      <Unknown index="12" dependencies="2 3 4 5 6 7 8 9 10"/>
      <Unknown index="13" dependencies="2 3 4 5 6 7 8 9 10"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>

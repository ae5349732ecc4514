<?xml version="1.0" encoding="UTF-8"?>
<!-- Flexible axis, FMI 3.0 co-simulation. The build generates the C variable table from this file and
     checks it against modelDescription.fmi2.xml: keep names, value references, starts and ranges equal. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="flexible_axis"
  instantiationToken="{3b9d7c1e-5a2f-4e8b-9c61-0f7a2d4e8b15}"
  description="Two-mass flexible axis: motor and load coupled by a spring-damper, viscous damping on both, Coulomb friction with stick-slip on the motor; output the load position"
  generationTool="offset-free-eompc models"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="flexible_axis"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"
    providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false"/>

  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <EnumerationType name="Friction" description="Friction on the motor">
      <Item name="off" value="0" description="no friction: the linear two-mass model"/>
      <Item name="physical" value="1" description="Coulomb friction on the motor opposes its motion, stick-slip with a static band"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Information"/>
    <Category name="logStatusWarning" description="Warnings"/>
    <Category name="logStatusDiscard" description="Discarded steps"/>
    <Category name="logStatusError" description="Errors: refused values and calls"/>
    <Category name="logStatusFatal" description="Fatal errors"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <Float64 name="motor_current" valueReference="1" causality="input" variability="continuous" unit="A" start="0" description="Motor current i"/>
    <Float64 name="load_position" valueReference="10" causality="output" variability="continuous" initial="calculated" unit="m" description="Load position x2"/>
    <Float64 name="load_velocity" valueReference="11" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Load velocity"/>
    <Float64 name="motor_position" valueReference="12" causality="output" variability="continuous" initial="calculated" unit="m" description="Motor position x1"/>
    <Float64 name="motor_velocity" valueReference="13" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Motor velocity"/>
    <Float64 name="friction_current" valueReference="14" causality="output" variability="continuous" initial="calculated" unit="A" description="Friction acting on the motor from now on, as a current (friction force / force_constant; 0 when friction = off)"/>
    <Boolean name="stuck" valueReference="15" causality="output" variability="discrete" initial="calculated" description="Static friction holds the motor (physical friction)"/>
    <Float64 name="motor_mass" valueReference="20" causality="parameter" variability="fixed" initial="exact" unit="kg" start="3" min="1e-06" description="Motor (carriage) mass m1"/>
    <Float64 name="load_mass" valueReference="21" causality="parameter" variability="fixed" initial="exact" unit="kg" start="2" min="1e-06" description="Load mass m2"/>
    <Float64 name="stiffness" valueReference="22" causality="parameter" variability="fixed" initial="exact" unit="N/m" start="10000" min="1e-06" description="Coupling spring stiffness k"/>
    <Float64 name="coupling_damping" valueReference="23" causality="parameter" variability="fixed" initial="exact" unit="N.s/m" start="2" min="0" description="Coupling damper c, acting on the relative velocity"/>
    <Float64 name="motor_damping" valueReference="24" causality="parameter" variability="fixed" initial="exact" unit="N.s/m" start="30" min="0" description="Viscous damping b1 of the motor"/>
    <Float64 name="load_damping" valueReference="25" causality="parameter" variability="fixed" initial="exact" unit="N.s/m" start="1" min="0" description="Viscous damping b2 of the load"/>
    <Float64 name="force_constant" valueReference="26" causality="parameter" variability="fixed" initial="exact" unit="N/A" start="20" min="1e-06" description="Motor force constant Kf"/>
    <Float64 name="coulomb_current" valueReference="27" causality="parameter" variability="fixed" initial="exact" unit="A" start="0.2" min="0" description="Coulomb (kinetic) friction level on the motor, as a current"/>
    <Float64 name="static_current" valueReference="28" causality="parameter" variability="fixed" initial="exact" unit="A" start="0.2" min="0" description="Breakaway (static) friction level on the motor, as a current; must be >= coulomb_current"/>
    <Enumeration name="friction" valueReference="29" declaredType="Friction" causality="parameter" variability="fixed" initial="exact" start="1" description="Friction model"/>
    <Float64 name="initial_position" valueReference="30" causality="parameter" variability="fixed" initial="exact" unit="m" start="0" description="Position of both masses at the start, at rest, the spring relaxed"/>
    <Float64 name="internal_step" valueReference="31" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.0001" min="1e-09" max="1" description="Largest internal step; each communication step is split into equal steps no longer than this"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="10" dependencies=""/>
    <Output valueReference="11" dependencies=""/>
    <Output valueReference="12" dependencies=""/>
    <Output valueReference="13" dependencies=""/>
    <Output valueReference="14" dependencies="1"/>
    <Output valueReference="15" dependencies="1"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="15"/>
  </ModelStructure>

</fmiModelDescription>

<?xml version="1.0" encoding="UTF-8"?>
<!-- Linear motor, FMI 3.0 co-simulation. The build generates the C variable table from this file and
     checks it against modelDescription.fmi2.xml: keep names, value references, starts and ranges equal. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="linear_motor"
  instantiationToken="{f40f2aee-930f-4750-8bc1-7c04eb43cdef}"
  description="Current-driven linear motor: mass-damper with Coulomb friction (stick-slip or the paper's input disturbance) and a cogging table"
  generationTool="offset-free-eompc models"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="linear_motor"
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
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <EnumerationType name="FrictionModel" description="Friction and cogging model">
      <Item name="off" value="0" description="no friction, no cogging: the plain mass-damper"/>
      <Item name="physical" value="1" description="friction opposes the motion, stick-slip with a static band"/>
      <Item name="paper" value="2" description="u_eff = u + dir*coulomb_current + cog(x), direction held through rest"/>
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
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" unit="A" start="0" description="Motor current"/>
    <Float64 name="position" valueReference="10" causality="output" variability="continuous" initial="calculated" unit="m" description="Carriage position"/>
    <Float64 name="velocity" valueReference="11" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Carriage velocity"/>
    <Float64 name="disturbance" valueReference="12" causality="output" variability="continuous" initial="calculated" unit="A" description="Disturbance current acting now, u_eff - u (friction plus cogging)"/>
    <Float64 name="cogging" valueReference="13" causality="output" variability="continuous" initial="calculated" unit="A" description="Cogging current at the current position, cogging_scale * table (0 when friction_model = off)"/>
    <Boolean name="stuck" valueReference="14" causality="output" variability="discrete" initial="calculated" description="Static friction holds the carriage (physical model)"/>
    <Float64 name="mass" valueReference="20" causality="parameter" variability="fixed" initial="exact" unit="kg" start="5" min="1e-06" description="Moving mass"/>
    <Float64 name="damping" valueReference="21" causality="parameter" variability="fixed" initial="exact" unit="N.s/m" start="92.5" min="0" description="Viscous damping"/>
    <Float64 name="force_constant" valueReference="22" causality="parameter" variability="fixed" initial="exact" unit="N/A" start="20.93" min="1e-06" description="Motor force constant"/>
    <Float64 name="coulomb_current" valueReference="23" causality="parameter" variability="fixed" initial="exact" unit="A" start="0.3" min="0" description="Coulomb (kinetic) friction level, as a current"/>
    <Float64 name="static_current" valueReference="24" causality="parameter" variability="fixed" initial="exact" unit="A" start="0.3" min="0" description="Breakaway (static) friction level of the physical model, as a current; must be >= coulomb_current"/>
    <Float64 name="cogging_scale" valueReference="25" causality="parameter" variability="fixed" initial="exact" start="1" min="0" description="Scale of the cogging table (0: no cogging)"/>
    <Float64 name="cogging_period" valueReference="26" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.03" min="1e-06" description="Cogging period (magnet pole pitch); the table is stretched to it"/>
    <Float64 name="initial_position" valueReference="27" causality="parameter" variability="fixed" initial="exact" unit="m" start="0" description="Position at the start, at rest"/>
    <Enumeration name="friction_model" valueReference="28" declaredType="FrictionModel" causality="parameter" variability="fixed" initial="exact" start="1" description="Friction and cogging model"/>
    <Float64 name="internal_step" valueReference="29" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.001" min="1e-09" max="1" description="Largest internal step; each communication step is split into equal steps no longer than this"/>
    <Float64 name="direction_hysteresis" valueReference="31" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.001" min="0" description="Paper model: distance the carriage must travel against the held direction before the direction flips (0: the sign of the velocity)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="10" dependencies=""/>
    <Output valueReference="11" dependencies=""/>
    <Output valueReference="12" dependencies="1"/>
    <Output valueReference="13" dependencies=""/>
    <Output valueReference="14" dependencies="1"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
  </ModelStructure>

</fmiModelDescription>

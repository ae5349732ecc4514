<?xml version="1.0" encoding="UTF-8"?>
<!-- Linear motor, FMI 2.0 co-simulation. The build generates the C variable table from this file and
     checks it against modelDescription.fmi3.xml: keep names, value references, starts and ranges equal. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="linear_motor"
  guid="{f40f2aee-930f-4750-8bc1-7c04eb43cdef}"
  description="Current-driven linear motor: mass-damper with Coulomb friction (stick-slip or the paper's input disturbance) and a cogging table"
  generationTool="offset-free-eompc models"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="linear_motor"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>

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
    <SimpleType name="FrictionModel" description="Friction and cogging model">
      <Enumeration>
        <Item name="off" value="0" description="no friction, no cogging: the plain mass-damper"/>
        <Item name="physical" value="1" description="friction opposes the motion, stick-slip with a static band"/>
        <Item name="paper" value="2" description="u_eff = u + dir*coulomb_current + cog(x), direction held through rest"/>
      </Enumeration>
    </SimpleType>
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
    <!-- 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous" description="Motor current">
      <Real unit="A" start="0"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="position" valueReference="10" causality="output" variability="continuous" initial="calculated" description="Carriage position">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="velocity" valueReference="11" causality="output" variability="continuous" initial="calculated" description="Carriage velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="disturbance" valueReference="12" causality="output" variability="continuous" initial="calculated" description="Disturbance current acting now, u_eff - u (friction plus cogging)">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="cogging" valueReference="13" causality="output" variability="continuous" initial="calculated" description="Cogging current at the current position, cogging_scale * table (0 when friction_model = off)">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="stuck" valueReference="14" causality="output" variability="discrete" initial="calculated" description="Static friction holds the carriage (physical model)">
      <Boolean/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="mass" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Moving mass">
      <Real unit="kg" start="5" min="1e-06"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="damping" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Viscous damping">
      <Real unit="N.s/m" start="92.5" min="0"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="force_constant" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Motor force constant">
      <Real unit="N/A" start="20.93" min="1e-06"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="coulomb_current" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Coulomb (kinetic) friction level, as a current">
      <Real unit="A" start="0.3" min="0"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="static_current" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Breakaway (static) friction level of the physical model, as a current; must be >= coulomb_current">
      <Real unit="A" start="0.3" min="0"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="cogging_scale" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Scale of the cogging table (0: no cogging)">
      <Real start="1" min="0"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="cogging_period" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Cogging period (magnet pole pitch); the table is stretched to it">
      <Real unit="m" start="0.03" min="1e-06"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="initial_position" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="Position at the start, at rest">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="friction_model" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Friction and cogging model">
      <Enumeration declaredType="FrictionModel" start="1"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="internal_step" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="Largest internal step; each communication step is split into equal steps no longer than this">
      <Real unit="s" start="0.001" min="1e-09" max="1"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="direction_hysteresis" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Paper model: distance the carriage must travel against the held direction before the direction flips (0: the sign of the velocity)">
      <Real unit="m" start="0.001" min="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies="2"/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>

<?xml version="1.0" encoding="UTF-8"?>
<!-- Flexible axis, FMI 2.0 co-simulation. The build generates the C variable table from this file and
     checks it against modelDescription.fmi3.xml: keep names, value references, starts and ranges equal. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="flexible_axis"
  guid="{3b9d7c1e-5a2f-4e8b-9c61-0f7a2d4e8b15}"
  description="Two-mass flexible axis: motor and load coupled by a spring-damper, viscous damping on both, Coulomb friction with stick-slip on the motor; output the load position"
  generationTool="offset-free-eompc models"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="flexible_axis"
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
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="Friction" description="Friction on the motor">
      <Enumeration>
        <Item name="off" value="0" description="no friction: the linear two-mass model"/>
        <Item name="physical" value="1" description="Coulomb friction on the motor opposes its motion, stick-slip with a static band"/>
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
    <ScalarVariable name="motor_current" valueReference="1" causality="input" variability="continuous" description="Motor current i">
      <Real unit="A" start="0"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="load_position" valueReference="10" causality="output" variability="continuous" initial="calculated" description="Load position x2">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="load_velocity" valueReference="11" causality="output" variability="continuous" initial="calculated" description="Load velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="motor_position" valueReference="12" causality="output" variability="continuous" initial="calculated" description="Motor position x1">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="motor_velocity" valueReference="13" causality="output" variability="continuous" initial="calculated" description="Motor velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="friction_current" valueReference="14" causality="output" variability="continuous" initial="calculated" description="Friction acting on the motor from now on, as a current (friction force / force_constant; 0 when friction = off)">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="stuck" valueReference="15" causality="output" variability="discrete" initial="calculated" description="Static friction holds the motor (physical friction)">
      <Boolean/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="motor_mass" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Motor (carriage) mass m1">
      <Real unit="kg" start="3" min="1e-06"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="load_mass" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Load mass m2">
      <Real unit="kg" start="2" min="1e-06"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="stiffness" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Coupling spring stiffness k">
      <Real unit="N/m" start="10000" min="1e-06"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="coupling_damping" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Coupling damper c, acting on the relative velocity">
      <Real unit="N.s/m" start="2" min="0"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="motor_damping" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Viscous damping b1 of the motor">
      <Real unit="N.s/m" start="30" min="0"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="load_damping" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Viscous damping b2 of the load">
      <Real unit="N.s/m" start="1" min="0"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="force_constant" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Motor force constant Kf">
      <Real unit="N/A" start="20" min="1e-06"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="coulomb_current" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="Coulomb (kinetic) friction level on the motor, as a current">
      <Real unit="A" start="0.2" min="0"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="static_current" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Breakaway (static) friction level on the motor, as a current; must be >= coulomb_current">
      <Real unit="A" start="0.2" min="0"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="friction" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="Friction model">
      <Enumeration declaredType="Friction" start="1"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="initial_position" valueReference="30" causality="parameter" variability="fixed" initial="exact" description="Position of both masses at the start, at rest, the spring relaxed">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="internal_step" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Largest internal step; each communication step is split into equal steps no longer than this">
      <Real unit="s" start="0.0001" min="1e-09" max="1"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies="2"/>
      <Unknown index="8" dependencies="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>

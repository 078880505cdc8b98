<?xml version="1.0"?>
<package format="2">
  <name>drake_flowfield_models</name>
  <version>0.1.0</version>
  <description>Robot and scene descriptions of drake_flowfield.</description>
  <maintainer email="drake_flowfield@example.invalid">drake_flowfield developers</maintainer>
  <license>MIT</license>
</package>

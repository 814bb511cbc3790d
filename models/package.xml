<?xml version="1.0"?>
<package format="2">
  <name>drake_wbgrasp</name>
  <version>0.1.0</version>
  <description>Models of drake_wbgrasp: a Robonaut-like hand-arm and a cylinder.</description>
  <maintainer email="drake_wbgrasp@example.invalid">drake_wbgrasp developers</maintainer>
  <license>BSD-3-Clause</license>
</package>

<!-- windcap's Mitsuba 3 scene template: windcap fills each {{name}} for every frame (the
     camera, the lights, the shapes: one binary PLY per mesh). Copy it and edit the lights,
     the integrator or the film; keep the placeholders. The volumetric path tracer, for its
     shadow rays pass through a mask BSDF (leaf cards cut out by their alpha): the plain path
     tracer stops them at the card. -->
<scene version="3.0.0">
  <integrator type="volpath">
    <integer name="max_depth" value="4"/>
    <boolean name="hide_emitters" value="true"/>
  </integrator>
  <sensor type="perspective">
    <string name="fov_axis" value="x"/>
    <float name="fov" value="{{fov}}"/>
    <transform name="to_world">
      <lookat origin="{{origin}}" target="{{target}}" up="{{up}}"/>
    </transform>
    <sampler type="independent">
      <integer name="sample_count" value="{{spp}}"/>
    </sampler>
    <film type="hdrfilm">
      <integer name="width" value="{{width}}"/>
      <integer name="height" value="{{height}}"/>
      <string name="pixel_format" value="rgba"/>
      <string name="component_format" value="float32"/>
      <rfilter type="box"/>
    </film>
  </sensor>
  <emitter type="directional">
    <vector name="direction" value="{{sun_direction}}"/>
    <rgb name="irradiance" value="{{sun_irradiance}}"/>
  </emitter>
  <emitter type="constant">
    <rgb name="radiance" value="{{sky_radiance}}"/>
  </emitter>
{{shapes}}
</scene>

// windcap's POV-Ray 3.7 scene template: windcap fills each {{name}} for every frame (the
// camera, the lights, one mesh2 include per mesh). Copy it and edit the lights or the finish;
// keep the placeholders. Coordinates arrive already in POV-Ray's left-handed frame.
#version 3.7;
global_settings { assumed_gamma 1.0 ambient_light rgb {{sky_radiance}} }
#declare windcap_finish = finish { ambient 0.35 diffuse 0.75 };
camera {
  perspective
  location {{origin}}
  look_at {{target}}
  sky {{up}}
  right x*{{aspect}}
  up y
  angle {{fov}}
}
light_source { {{sun}} color rgb {{sun_irradiance}} parallel point_at {{target}} }
{{meshes}}

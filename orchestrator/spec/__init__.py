"""The toolkit a protocol's parts are written with — problems at file:line:col, the YAML
layer, JSON Schema builders, the core defaults and seeded draws. The protocol loader and every
phase kind (built in or a plug-in's) use it; it imports neither of them, so the arrows point
one way: protocol -> registry -> phases -> spec."""

"""Internal. The model: a problem file read and validated (yamlfile, spec, ipopt_options),
its expressions (expr), the explicit problem (problem), the desensitization methods
(formulations, desensitize) and the checks made before solving (freetime, smoothness)."""

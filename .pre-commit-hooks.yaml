- id: usdsmile-validate
  name: usdsmile validate
  description: check face assets (smile rig, key points, smile parameter sets, stage metadata)
  entry: usdsmile validate
  language: python
  files: \.(usd|usda|usdc|usdz)$
  require_serial: false

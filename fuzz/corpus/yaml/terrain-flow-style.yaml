terrain: {resolution: 0.04, size: [4.0, 4.0]}

pushes: &p {enabled: false}
trial: {settle_time: 0.0}

//! Every parameter receives a non-zero gradient (the fused candle ops would silently pass none).
use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use fafp_predictor_net::batch::{build, Item};
use fafp_predictor_net::data::prepare_all;
use fafp_predictor_net::model::PredictorNet;
use fafp_predictor_net::stats::Stats;
use fafp_predictor_net::{synthetic, train::mamba_init, Config};

#[test]
fn every_parameter_gets_a_gradient() {
    let cfg = Config::tiny();
    let s = synthetic::samples(8, 1, cfg.history, cfg.horizon, cfg.dt);
    let p = prepare_all(&s, &cfg).unwrap();
    let stats = Stats::fit(p.iter().map(|x| (&x.feats, x.residual(&cfg))), cfg.horizon);
    let vm = VarMap::new();
    let net = PredictorNet::new(&cfg, &stats, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
    mamba_init(&vm, &cfg, 0).unwrap();
    let items: Vec<Item> = p.iter().map(|x| Item { canon: &x.canon, feats: &x.feats }).collect();
    let batch = build(&items, &cfg, &stats, &Device::Cpu).unwrap();
    let (fut, logits) = net.forward(&batch).unwrap();
    assert_eq!(fut.dims(), &[8, cfg.k, cfg.horizon, 3]);
    assert_eq!(logits.dims(), &[8, cfg.k]);
    let w = Tensor::randn(0f32, 1.0, (8, cfg.k), &Device::Cpu).unwrap();
    let loss = (fut.sqr().unwrap().mean_all().unwrap() + (logits * w).unwrap().mean_all().unwrap()).unwrap();
    let grads = loss.backward().unwrap();
    let data = vm.data().lock().unwrap();
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let g = grads.get(data[name].as_tensor()).unwrap_or_else(|| panic!("no gradient for {name}"));
        let n = g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(n.is_finite() && n > 0.0, "zero/non-finite gradient for {name}: {n}");
    }
}

use vocesc_core::orbit::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let periods: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(100);
    let model = vocesc_core::Model::load(&path).unwrap();
    let settings = Settings::default();
    let mut map = PeriodMap::new(&model, settings.options()).unwrap();
    let t = std::time::Instant::now();
    let guess = warm_up(&mut map, &model, periods).unwrap();
    println!("warm-up {:?} in {:?}", guess, t.elapsed());
    let t = std::time::Instant::now();
    match find_orbit(&mut map, &guess, &settings) {
        Ok(o) => {
            println!(
                "found in {:?}: res {:.2e} it {} start {:?}",
                t.elapsed(),
                o.residual,
                o.iterations,
                o.start
            );
            println!(
                "mean {:?}\nripple {:?}\ndrift {:?}\nmu {:?}\nmax {} decay {} {:?}",
                o.mean,
                o.ripple(),
                o.drift,
                o.multipliers,
                o.max_multiplier,
                o.decay_rate,
                o.stability
            );
        }
        Err(e) => println!("err {e} in {:?}", t.elapsed()),
    }
}

use sylva::{FixedModel, models::feric8::Feric8, models::feric3::Feric3};
fn main() {
    let m = Feric8.mass_matrix(&[0.0; 8]);
    println!("feric8 diag swing/boom/stick: {:.0} {:.0} {:.0}", m[3][3], m[4][4], m[5][5]);
    let m3 = Feric3.mass_matrix(&[0.0; 3]);
    println!("feric3 diag: {:.0} {:.0} {:.0}", m3[0][0], m3[1][1], m3[2][2]);
    println!("targets: 105820 123714 37953");
    println!("tau home: {:?}", Feric8.inverse_dynamics(&[0.0;8], &[0.0;8], &[0.0;8]));
}
